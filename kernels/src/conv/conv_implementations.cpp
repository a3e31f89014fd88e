#include "lasernet/kernels/conv_implementations.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace lasernet::kernels {

using Index = std::int64_t;

const char* layout_name(Layout layout) { return layout == Layout::kNhwc ? "nhwc" : "nchw"; }

std::int64_t ConvLayer::out_h() const { return transposed ? window.out_h() : conv_shape().out_h(); }
std::int64_t ConvLayer::out_w() const { return transposed ? window.out_w() : conv_shape().out_w(); }

Conv2dShape ConvLayer::conv_shape() const {
  Conv2dShape s;
  static_cast<ConvWindow&>(s) = window;
  return s;
}

std::size_t ConvLayer::weight_floats() const {
  return static_cast<std::size_t>(window.in_channels * window.out_channels * window.kernel_h * window.kernel_w);
}

void ConvLayer::validate() const {
  if (transposed) {
    validate_conv_transpose2d_shape(window);
  } else {
    validate_conv2d_shape(conv_shape());
  }
}

void quantize_conv_weights(const ConvLayer& layer, const float* weight, const float* input_scales, float* integers,
                           float* scales) {
  const ConvTranspose2dShape& w = layer.window;
  const Index taps = w.kernel_h * w.kernel_w;
  // Weight (co, ci, tap) of either layout.
  const auto at = [&](Index co, Index ci, Index tap) {
    return layer.transposed ? (ci * w.out_channels + co) * taps + tap : (co * w.in_channels + ci) * taps + tap;
  };
  const auto scaled = [&](Index co, Index ci, Index tap) {
    return weight[at(co, ci, tap)] * (input_scales != nullptr ? input_scales[ci] : 1.0f);
  };
  for (Index co = 0; co < w.out_channels; ++co) {
    float largest = 0.0f;
    for (Index ci = 0; ci < w.in_channels; ++ci)
      for (Index tap = 0; tap < taps; ++tap) largest = std::max(largest, std::fabs(scaled(co, ci, tap)));
    const float scale = largest > 0.0f ? largest / 127.0f : 1.0f;
    scales[co] = scale;
    const float inverse = 1.0f / scale;
    for (Index ci = 0; ci < w.in_channels; ++ci)
      for (Index tap = 0; tap < taps; ++tap)
        integers[at(co, ci, tap)] = quantize(scaled(co, ci, tap), inverse, DType::kS8);
  }
}

namespace {

std::atomic<int>& algorithm_setting() {
  static std::atomic<int> setting{[] {
    const char* text = std::getenv("LASERNET_CONV");
    return static_cast<int>(text != nullptr && *text != '\0' ? parse_conv_algorithm(text) : ConvAlgorithm::kAuto);
  }()};
  return setting;
}

}  // namespace

ConvAlgorithm conv_algorithm() { return static_cast<ConvAlgorithm>(algorithm_setting().load()); }

void set_conv_algorithm(ConvAlgorithm algorithm) { algorithm_setting().store(static_cast<int>(algorithm)); }

ConvAlgorithm parse_conv_algorithm(const std::string& text) {
  if (text == "auto") return ConvAlgorithm::kAuto;
  if (text == "direct") return ConvAlgorithm::kDirect;
  if (text == "winograd") return ConvAlgorithm::kWinograd;
  throw std::invalid_argument("LASERNET_CONV: \"" + text + "\" is not auto, direct or winograd");
}

const char* conv_algorithm_name(ConvAlgorithm algorithm) {
  switch (algorithm) {
    case ConvAlgorithm::kDirect:
      return "direct";
    case ConvAlgorithm::kWinograd:
      return "winograd";
    case ConvAlgorithm::kAuto:
      break;
  }
  return "auto";
}

bool usable(const ConvImplementation& impl, const ConvLayer& layer) {
  return (active_features() & impl.features) == impl.features && impl.applies(layer);
}

const ConvImplementation& choose_conv_implementation(const ConvLayer& layer, DType activations, const Layout* layout) {
  std::string lacking;
  for (const ConvImplementation& impl : conv_implementations()) {
    if (impl.activations != activations || (layout != nullptr && impl.layout != *layout)) continue;
    if (usable(impl, layer)) return impl;
    const CpuFeatures missing = impl.features & ~active_features();
    if (missing != 0 && impl.applies(layer))
      lacking += std::string(lacking.empty() ? "" : "; ") + impl.name + " needs " + describe_features(missing);
  }
  throw std::invalid_argument(std::string("conv: no ") + dtype_name(activations) + " implementation takes this layer" +
                              (layout != nullptr ? std::string(" in layout ") + layout_name(*layout) : "") +
                              " (batch " + std::to_string(layer.window.batch) + ")" +
                              (lacking.empty() ? ""
                                               : ": " + lacking +
                                                     " (not on this CPU, or withheld by LASERNET_ISA or "
                                                     "LASERNET_ISA_MASK)"));
}

}  // namespace lasernet::kernels
