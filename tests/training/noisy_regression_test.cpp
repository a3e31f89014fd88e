#include "lasernet/training/noisy_regression.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace lasernet::training {
namespace {

// What LaserNet regresses: corner offsets of up to 2.5 m from the pixel's point, with annotation
// noise from 2 cm (a well-seen car) to 0.5 m (a far, sparse one).
RegressionProblem problem() {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> where(-2.5, 2.5), noise(0.02, 0.5);
  std::vector<double> truth, scale;
  for (int i = 0; i < 400; ++i) {
    truth.push_back(where(rng));
    scale.push_back(noise(rng));
  }
  return make_noisy_labels(truth, scale, 3);
}

TEST(NoisyRegression, NllScaleCollapsesAndItsGradientsGrow) {
  TrainingOptions o;
  o.loss = BoxLoss::kNll;
  o.epochs = 3000;
  o.learning_rate = 0.01;
  const auto h = train(problem(), o);
  // NLL keeps pulling b_hat down as the fit to the noisy labels tightens; with plain SGD it stops
  // only where the step lr / b_hat on the mean makes the error oscillate at b_hat, i.e. at
  // b_hat ~ sqrt(lr / 2) = 0.07 for every label whatever its noise (0.02 to 0.5).
  EXPECT_LT(h.back().mean_scale, 0.1);
  EXPECT_LT(h.back().mean_error_to_label, 0.1);
  EXPECT_GT(h.back().scale_vs_label_scale, 0.5);
  // The mean's gradient, 1 / b_hat, grows from 1 to ~14 and never dies out.
  EXPECT_NEAR(h.front().mean_abs_grad_mean, 1.0, 0.05);
  for (std::size_t e = h.size() - 100; e < h.size(); ++e) ASSERT_GT(h[e].mean_abs_grad_mean, 10.0) << e;
  // A smaller step collapses the scale further: the floor is the optimiser's, not the data's.
  o.learning_rate = 0.0025;
  o.epochs = 12000;
  EXPECT_LT(train(problem(), o).back().mean_scale, 0.6 * h.back().mean_scale);
}

TEST(NoisyRegression, KlSettlesWithScalesThatTrackTheLabelNoise) {
  TrainingOptions o;
  o.loss = BoxLoss::kKl;
  o.epochs = 3000;
  o.learning_rate = 0.01;
  const RegressionProblem p = problem();
  const auto h = train(p, o);
  // Gradients die out and b_hat converges to each label's own b (KL's minimum), within 5%.
  EXPECT_LT(h.back().mean_abs_grad_mean, 0.05);
  EXPECT_LT(h.back().mean_abs_grad_log_scale, 0.01);
  EXPECT_LT(h.back().scale_vs_label_scale, 0.05);
  double mean_label_scale = 0;
  for (double b : p.label_scale) mean_label_scale += b;
  EXPECT_NEAR(h.back().mean_scale, mean_label_scale / p.label_scale.size(),
              0.05 * mean_label_scale / p.label_scale.size());
  // The loss falls monotonically after the first epochs: no instability.
  for (std::size_t e = 100; e < h.size(); ++e) ASSERT_LE(h[e].loss, h[e - 1].loss + 1e-12) << e;
}

TEST(NoisyRegression, IsDeterministic) {
  TrainingOptions o;
  o.epochs = 50;
  const auto a = train(problem(), o), b = train(problem(), o);
  EXPECT_EQ(a.back().loss, b.back().loss);
  EXPECT_EQ(a.back().mean_scale, b.back().mean_scale);
}

}  // namespace
}  // namespace lasernet::training
