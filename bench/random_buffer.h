#pragma once

#include <cstddef>
#include <random>

#include "lasernet/kernels/aligned_buffer.h"

namespace lasernet::bench {

// Uniform values in [-1, 1): inputs whose products neither overflow nor are all zero.
inline kernels::AlignedBuffer random_buffer(std::size_t n, unsigned seed) {
  kernels::AlignedBuffer buf(n);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) buf[i] = dist(rng);
  return buf;
}

}  // namespace lasernet::bench
