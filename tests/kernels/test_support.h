#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/dtype.h"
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

// A 1x1 convolution of 8 channels: a layer that only the direct algorithms take.
inline kernels::ConvLayer direct_only_layer() {
  kernels::ConvLayer layer;
  layer.window.in_channels = layer.window.out_channels = 8;
  layer.window.in_h = layer.window.in_w = 4;
  return layer;
}

// The first implementation of `activations` in kernels::conv_implementations() that needs no
// feature outside `features` and takes `layer`: what a load picks for it on a CPU with those
// features. Tests ask the list rather than keep its names, so a new variant changes no test's
// expectations.
inline std::string first_implementation(kernels::DType activations, kernels::CpuFeatures features,
                                        const kernels::ConvLayer& layer = direct_only_layer()) {
  for (const kernels::ConvImplementation& impl : kernels::conv_implementations())
    if (impl.activations == activations && (impl.features & ~features) == 0 && impl.applies(layer)) return impl.name;
  return "none";
}

inline bool is_winograd(const kernels::ConvImplementation& impl) {
  return std::string(impl.name).rfind("winograd_", 0) == 0;
}

// The bf16 and int8 implementations an unrestricted load picks on a CPU with their dot products
// (their names are what a refusal names when that feature is withheld).
inline std::string bf16_implementation() {
  return first_implementation(kernels::DType::kBf16, kernels::active_features() | kernels::kBf16DotFeature);
}
inline std::string int8_implementation() {
  return first_implementation(kernels::DType::kU8, kernels::active_features() | kernels::kInt8DotFeature);
}

// The fp32 implementation an unrestricted load picks for `layer` on this CPU.
inline std::string best_f32_implementation(const kernels::ConvLayer& layer = direct_only_layer()) {
  return first_implementation(kernels::DType::kF32, kernels::detected_features(), layer);
}

// "<implementation> needs <feature>", the refusal choose_conv_implementation gives when only that
// feature is missing.
inline std::string needs(const std::string& implementation, kernels::CpuFeature feature) {
  return implementation + " needs " + kernels::feature_name(feature);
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
