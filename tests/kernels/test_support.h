#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "lasernet/kernels/isa.h"

namespace lasernet::test {

// Caps the kernels at one ISA for the lifetime of the object.
class ScopedIsa {
 public:
  explicit ScopedIsa(kernels::Isa isa) : previous_(kernels::active_isa()) { kernels::set_isa_limit(isa); }
  ~ScopedIsa() { kernels::set_isa_limit(previous_); }
  ScopedIsa(const ScopedIsa&) = delete;
  ScopedIsa& operator=(const ScopedIsa&) = delete;

 private:
  kernels::Isa previous_;
};

// Withholds CPU features from the kernels for the lifetime of the object.
class ScopedFeatureMask {
 public:
  explicit ScopedFeatureMask(kernels::CpuFeatures withheld) : previous_(kernels::feature_mask()) {
    kernels::set_feature_mask(withheld);
  }
  ~ScopedFeatureMask() { kernels::set_feature_mask(previous_); }
  ScopedFeatureMask(const ScopedFeatureMask&) = delete;
  ScopedFeatureMask& operator=(const ScopedFeatureMask&) = delete;

 private:
  kernels::CpuFeatures previous_;
};

inline std::vector<float> random_floats(std::size_t n, std::mt19937& rng, float lo = -1.0f, float hi = 1.0f) {
  std::uniform_real_distribution<float> dist(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng);
  return v;
}

// Unit roundoff of float: the relative error of one correctly rounded operation.
constexpr double kFloatUnitRoundoff = 5.9604644775390625e-8;  // 2^-24

// Forward error bound of a float dot product of length n in any order, with or without FMA
// (Higham, Accuracy and Stability of Numerical Algorithms, eq. 3.5: gamma_n = n u / (1 - n u)),
// applied to sum |a_i b_i|. `extra_ops` counts further roundings (bias, residual, BN terms).
inline double dot_error_bound(std::int64_t n, double abs_sum, int extra_ops = 0) {
  const double nu = static_cast<double>(n + extra_ops) * kFloatUnitRoundoff;
  return nu / (1.0 - nu) * abs_sum + 1e-30;
}

inline std::string isa_label(kernels::Isa isa, int threads) {
  return std::string(kernels::isa_name(isa)) + "/threads:" + std::to_string(threads);
}

}  // namespace lasernet::test
