#include "lasernet/training/noisy_regression.h"

#include <cmath>
#include <random>

#include "lasernet/training/laplace_loss.h"

namespace lasernet::training {

RegressionProblem make_noisy_labels(const std::vector<double>& truth, const std::vector<double>& noise_scale,
                                    std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::exponential_distribution<double> exponential(1.0);
  std::bernoulli_distribution coin(0.5);
  RegressionProblem p;
  p.truth = truth;
  p.label_scale = noise_scale;
  for (std::size_t i = 0; i < truth.size(); ++i)
    p.labels.push_back(truth[i] + (coin(rng) ? 1.0 : -1.0) * noise_scale[i] * exponential(rng));
  return p;
}

std::vector<EpochStats> train(const RegressionProblem& p, const TrainingOptions& options) {
  const std::size_t n = p.labels.size();
  std::vector<double> mean(n, 0.0), log_scale(n, std::log(options.initial_scale));
  std::vector<EpochStats> history;
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    EpochStats s;
    for (std::size_t i = 0; i < n; ++i) {
      const double b_hat = std::exp(log_scale[i]);
      const LaplaceLoss l = options.loss == BoxLoss::kNll ? laplace_nll(p.labels[i], mean[i], b_hat)
                                                          : laplace_kl(p.labels[i], mean[i], p.label_scale[i], b_hat);
      const double grad_log_scale = b_hat * l.d_scale;
      mean[i] -= options.learning_rate * l.d_mean;
      log_scale[i] -= options.learning_rate * grad_log_scale;
      s.loss += l.value;
      s.mean_abs_grad_mean += std::fabs(l.d_mean);
      s.mean_abs_grad_log_scale += std::fabs(grad_log_scale);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double b_hat = std::exp(log_scale[i]);
      s.mean_scale += b_hat;
      s.mean_error_to_label += std::fabs(mean[i] - p.labels[i]);
      s.mean_error_to_truth += std::fabs(mean[i] - p.truth[i]);
      s.scale_vs_label_scale += std::fabs(b_hat - p.label_scale[i]) / p.label_scale[i];
    }
    for (double* v : {&s.loss, &s.mean_scale, &s.mean_abs_grad_mean, &s.mean_abs_grad_log_scale, &s.mean_error_to_label,
                      &s.mean_error_to_truth, &s.scale_vs_label_scale})
      *v /= static_cast<double>(n);
    history.push_back(s);
  }
  return history;
}

}  // namespace lasernet::training
