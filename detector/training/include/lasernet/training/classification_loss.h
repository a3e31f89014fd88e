#pragma once

#include <cstddef>

namespace lasernet::training {

// Focal loss (Lin et al.) on softmax probabilities of `count` logits with true class `target`:
//   L = -(1 - p_t)^gamma log p_t,
// and its gradient with respect to every logit, written to `d_logits` (count values):
//   dL/dz_j = [gamma (1 - p_t)^(gamma - 1) p_t log p_t - (1 - p_t)^gamma] (delta_tj - p_j),
// with log p_t from the log-softmax. gamma = 0 is the cross-entropy; LaserNet uses gamma = 2.
double focal_loss(const float* logits, std::size_t count, std::size_t target, double gamma, double* d_logits);

// The mixture-weight loss: cross-entropy of the softmax over a class's K component logits towards
// the component k_star closest to the label (LaserNet's choice; the paper leaves it unchanged).
double mixture_weight_loss(const float* logits, std::size_t count, std::size_t k_star, double* d_logits);

}  // namespace lasernet::training
