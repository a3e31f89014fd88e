#include "lasernet/training/classification_loss.h"

#include <algorithm>
#include <cmath>

namespace lasernet::training {

double focal_loss(const float* logits, std::size_t count, std::size_t target, double gamma, double* d_logits) {
  double top = logits[0];
  for (std::size_t j = 1; j < count; ++j) top = std::max(top, static_cast<double>(logits[j]));
  double total = 0;
  for (std::size_t j = 0; j < count; ++j) total += std::exp(logits[j] - top);
  const double log_pt = logits[target] - top - std::log(total);
  const double pt = std::exp(log_pt);
  // 1 - p_t as the other classes' mass: accurate when p_t is close to 1, where 1 - p_t is not.
  double one_minus_pt = 0;
  for (std::size_t j = 0; j < count; ++j)
    if (j != target) one_minus_pt += std::exp(logits[j] - top) / total;
  const double modulating = std::pow(one_minus_pt, gamma);
  // d/dp_t of -(1 - p_t)^gamma log p_t, times p_t (the softmax Jacobian's common factor).
  const double factor =
      (gamma > 0 && one_minus_pt > 0 ? gamma * std::pow(one_minus_pt, gamma - 1) * pt * log_pt : 0.0) - modulating;
  for (std::size_t j = 0; j < count; ++j) {
    const double pj = std::exp(logits[j] - top) / total;
    d_logits[j] = factor * ((j == target ? 1.0 : 0.0) - pj);
  }
  return -modulating * log_pt;
}

double mixture_weight_loss(const float* logits, std::size_t count, std::size_t k_star, double* d_logits) {
  return focal_loss(logits, count, k_star, 0.0, d_logits);
}

}  // namespace lasernet::training
