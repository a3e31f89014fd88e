#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "lasernet/training/classification_loss.h"
#include "lasernet/training/laplace_loss.h"

namespace lasernet::training {
namespace {

// Central differences with step h have truncation error O(h^2 f''') and rounding error
// O(eps |f| / h); h = 1e-6 balances them near 1e-9 relative to the loss's scale, so 1e-5 relative
// (plus 1e-7 absolute) leaves margin without hiding a wrong factor.
constexpr double kStep = 1e-6;

void expect_near_relative(double got, double expected, const char* what, double y_hat, double b, double b_hat) {
  EXPECT_NEAR(got, expected, 1e-5 * std::fabs(expected) + 1e-7)
      << what << " at y_hat=" << y_hat << " b=" << b << " b_hat=" << b_hat;
}

TEST(LaplaceLoss, GradientsMatchCentralDifferencesOverAGrid) {
  const double y = 0.3;
  for (double error : {-3.0, -0.7, -0.05, 0.02, 0.4, 2.5})
    for (double b : {0.01, 0.1, 0.5, 2.0})
      for (double b_hat : {0.02, 0.2, 1.0, 3.0}) {
        const double y_hat = y - error;
        const LaplaceLoss kl = laplace_kl(y, y_hat, b, b_hat);
        const double dm =
            (laplace_kl(y, y_hat + kStep, b, b_hat).value - laplace_kl(y, y_hat - kStep, b, b_hat).value) / (2 * kStep);
        const double ds =
            (laplace_kl(y, y_hat, b, b_hat + kStep).value - laplace_kl(y, y_hat, b, b_hat - kStep).value) / (2 * kStep);
        expect_near_relative(kl.d_mean, dm, "KL d/dy_hat", y_hat, b, b_hat);
        expect_near_relative(kl.d_scale, ds, "KL d/db_hat", y_hat, b, b_hat);
        const LaplaceLoss nll = laplace_nll(y, y_hat, b_hat);
        expect_near_relative(
            nll.d_mean,
            (laplace_nll(y, y_hat + kStep, b_hat).value - laplace_nll(y, y_hat - kStep, b_hat).value) / (2 * kStep),
            "NLL d/dy_hat", y_hat, 0, b_hat);
        expect_near_relative(
            nll.d_scale,
            (laplace_nll(y, y_hat, b_hat + kStep).value - laplace_nll(y, y_hat, b_hat - kStep).value) / (2 * kStep),
            "NLL d/db_hat", y_hat, 0, b_hat);
      }
}

TEST(LaplaceLoss, KlIsZeroExactlyWhenThePredictionIsTheLabel) {
  for (double b : {0.01, 0.3, 2.0}) {
    const LaplaceLoss at_label = laplace_kl(1.0, 1.0, b, b);
    EXPECT_NEAR(at_label.value, 0.0, 1e-15);
    EXPECT_EQ(at_label.d_mean, 0.0);
    EXPECT_NEAR(at_label.d_scale, 0.0, 1e-12 / b);
    EXPECT_GT(laplace_kl(1.0, 1.1, b, b).value, 0.0);
    EXPECT_GT(laplace_kl(1.0, 1.0, b, 1.5 * b).value, 0.0);
  }
}

TEST(LaplaceLoss, LimitsOfEquations14And15) {
  // error -> 0 with b > 0: dL/dy_hat -> 0 and dL/db_hat -> (1 - b / b_hat) / b_hat.
  const double b = 0.2, b_hat = 0.5;
  double previous = 1e9;
  for (double error : {1e-1, 1e-2, 1e-3, 1e-4, 1e-6}) {
    const LaplaceLoss l = laplace_kl(0.0, error, b, b_hat);
    EXPECT_LT(std::fabs(l.d_mean), previous);
    previous = std::fabs(l.d_mean);
  }
  EXPECT_LT(previous, 1e-4);
  EXPECT_NEAR(laplace_kl(0.0, 1e-9, b, b_hat).d_scale, (1 - b / b_hat) / b_hat, 1e-7);
  // Against NLL, whose d/db_hat tends to 1 / b_hat and whose d/dy_hat stays 1 / b_hat.
  EXPECT_NEAR(laplace_nll(0.0, 1e-9, b_hat).d_scale, 1 / b_hat, 1e-7);
  EXPECT_NEAR(std::fabs(laplace_nll(0.0, 1e-9, b_hat).d_mean), 1 / b_hat, 1e-12);
}

TEST(LaplaceLoss, ZeroAndTinyLabelScalesGiveTheNllGradients) {
  for (double error : {0.0, 1e-3, 0.5, 40.0})
    for (double b : {0.0, 1e-300, 1e-30, 1e-12}) {
      const LaplaceLoss kl = laplace_kl(2.0, 2.0 - error, b, 0.3), nll = laplace_nll(2.0, 2.0 - error, 0.3);
      ASSERT_TRUE(std::isfinite(kl.d_mean) && std::isfinite(kl.d_scale));
      // exp(-error / b) is exactly 0 for error > 0 at these b, and the label term b e^... is below 1e-12.
      if (error > 0) {
        EXPECT_EQ(kl.d_mean, nll.d_mean);
      }
      EXPECT_NEAR(kl.d_scale, nll.d_scale, 1e-10);
    }
  EXPECT_EQ(laplace_kl(0, 1, 0.0, 1).value, std::numeric_limits<double>::infinity());
  // Large errors stay finite and linear in the error.
  const LaplaceLoss far = laplace_kl(0.0, 1e6, 0.1, 0.5);
  EXPECT_NEAR(far.value, std::log(0.5 / 0.1) + 1e6 / 0.5 - 1, 1e-6 * 1e6);
}

TEST(LaplaceLoss, AppendixClaimLargerLabelUncertaintyLowersTheLoss) {
  // For b_hat >= b2 > b1 > 0 and any error: KL(b1) > KL(b2).
  int checked = 0;
  for (double error : {0.0, 0.01, 0.1, 0.5, 1.0, 5.0})
    for (double b1 : {0.01, 0.05, 0.2})
      for (double b2 : {0.02, 0.1, 0.3, 1.0})
        for (double b_hat : {0.3, 1.0, 4.0}) {
          if (!(b_hat >= b2 && b2 > b1)) continue;
          EXPECT_GT(laplace_kl(0, error, b1, b_hat).value, laplace_kl(0, error, b2, b_hat).value)
              << error << " " << b1 << " " << b2 << " " << b_hat;
          ++checked;
        }
  EXPECT_GT(checked, 50);
  // And the claim needs b_hat >= b2: with b_hat well below b2 it can fail.
  EXPECT_LT(laplace_kl(0, 0, 0.01, 0.05).value, laplace_kl(0, 0, 1.0, 0.05).value);
}

TEST(FocalLoss, GradientMatchesCentralDifferencesAndReducesToCrossEntropy) {
  const std::vector<float> logits = {0.3f, -1.2f, 2.0f, 0.1f};
  for (double gamma : {0.0, 0.5, 2.0})
    for (std::size_t target = 0; target < logits.size(); ++target) {
      std::vector<double> grad(logits.size());
      focal_loss(logits.data(), logits.size(), target, gamma, grad.data());
      for (std::size_t j = 0; j < logits.size(); ++j) {
        // Float logits: a step of 1e-3 keeps the perturbation exact in float; the truncation
        // error O(h^2) is then 1e-6, within the 1e-5 tolerance.
        std::vector<float> up = logits, down = logits;
        up[j] += 1e-3f;
        down[j] -= 1e-3f;
        std::vector<double> scratch(logits.size());
        const double numeric = (focal_loss(up.data(), up.size(), target, gamma, scratch.data()) -
                                focal_loss(down.data(), down.size(), target, gamma, scratch.data())) /
                               (static_cast<double>(up[j]) - down[j]);
        EXPECT_NEAR(grad[j], numeric, 1e-5) << "gamma " << gamma << " target " << target << " logit " << j;
      }
    }
  std::vector<double> grad(4);
  // gamma = 0 is -log softmax: by hand for logits (0, 0, 0, log 5): p = (1, 1, 1, 5) / 8.
  const std::vector<float> simple = {0, 0, 0, std::log(5.0f)};
  EXPECT_NEAR(focal_loss(simple.data(), 4, 3, 0.0, grad.data()), -std::log(5.0 / 8.0), 1e-6);
  EXPECT_NEAR(grad[3], 5.0 / 8.0 - 1.0, 1e-6);
  EXPECT_NEAR(grad[0], 1.0 / 8.0, 1e-6);
  // gamma = 2 down-weights the easy example by (1 - p_t)^2.
  EXPECT_NEAR(focal_loss(simple.data(), 4, 3, 2.0, grad.data()), -std::pow(3.0 / 8.0, 2) * std::log(5.0 / 8.0), 1e-6);
  // A confident correct prediction: no NaN, loss and gradient near zero.
  const std::vector<float> sure = {-50, 50};
  EXPECT_LT(focal_loss(sure.data(), 2, 1, 2.0, grad.data()), 1e-40);
  EXPECT_TRUE(std::isfinite(grad[0]) && std::fabs(grad[0]) < 1e-40);
  EXPECT_NEAR(mixture_weight_loss(simple.data(), 4, 0, grad.data()), std::log(8.0), 1e-6);
}

}  // namespace
}  // namespace lasernet::training
