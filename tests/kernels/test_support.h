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

// This build's names for the low-precision convolutions and the feature each needs beyond the
// fp32 level (kernels::kBf16DotFeature, kernels::kInt8DotFeature), for tests that check which
// implementation runs or that its refusal names the missing feature.
#if defined(__aarch64__)
inline constexpr const char* kBf16Implementation = "brgemm:neon_bf16";
// The int8 tile an unrestricted load picks: USMMLA where I8MM is active, SDOT otherwise; a refusal
// for want of dotprod names both.
inline const char* int8_implementation() {
  return (kernels::active_features() & kernels::kFeatureI8mm) != 0 ? "brgemm:neon_i8mm" : "brgemm:neon_dotprod";
}
#else
inline constexpr const char* kBf16Implementation = "brgemm:avx512_bf16";
inline const char* int8_implementation() { return "brgemm:avx512_vnni"; }
#endif

// The fp32 implementation an unrestricted load picks for an NHWC layer on this CPU.
inline std::string best_f32_implementation() {
#if defined(__aarch64__)
  return "brgemm:neon";
#else
  if (kernels::detected_isa() == kernels::Isa::kAvx512) return "brgemm:avx512";
  return kernels::detected_isa() == kernels::Isa::kAvx2 ? "brgemm:avx2" : "gemm";
#endif
}

// "<implementation> needs <feature>", the refusal choose_conv_implementation gives when only that
// feature is missing.
inline std::string needs(const char* implementation, kernels::CpuFeature feature) {
  return std::string(implementation) + " needs " + kernels::feature_name(feature);
}

inline bool bf16_runs() { return (kernels::active_features() & kernels::kBf16DotFeature) != 0; }
inline bool int8_runs() { return (kernels::active_features() & kernels::kInt8DotFeature) != 0; }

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
