#pragma once

#include <cstdint>
#include <vector>

namespace lasernet::training {

// The thin training path: the box-regression part of LaserNet's loss on its own. Each label is
// one corner coordinate y_i = t_i + Laplace noise of scale b_i (its annotation noise); the model
// has, per label, a mean mu_i and a log-scale s_i (b_hat_i = exp(s_i)) — enough capacity to fit
// every noisy label exactly, as a large network eventually can. Plain SGD on the mean loss.
struct RegressionProblem {
  std::vector<double> truth;        // t_i
  std::vector<double> labels;       // y_i
  std::vector<double> label_scale;  // b_i, what the KL loss is told
};

// Labels from true corner coordinates with Laplace noise of the given per-label scales.
RegressionProblem make_noisy_labels(const std::vector<double>& truth, const std::vector<double>& noise_scale,
                                    std::uint64_t seed);

enum class BoxLoss { kNll, kKl };

struct EpochStats {
  double loss = 0;
  double mean_scale = 0;          // mean b_hat
  double mean_abs_grad_mean = 0;  // mean |dL/dmu|
  double mean_abs_grad_log_scale = 0;
  double mean_error_to_label = 0;   // mean |mu - y|
  double mean_error_to_truth = 0;   // mean |mu - t|
  double scale_vs_label_scale = 0;  // mean |b_hat - b| / b
};

struct TrainingOptions {
  BoxLoss loss = BoxLoss::kKl;
  int epochs = 200;
  double learning_rate = 0.05;
  double initial_scale = 1.0;
};

// Runs SGD from mu = 0, b_hat = initial_scale and returns one entry per epoch (after its update).
// Deterministic.
std::vector<EpochStats> train(const RegressionProblem& problem, const TrainingOptions& options);

}  // namespace lasernet::training
