#include "lasernet/kernels/conv_implementations.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "brgemm_conv.h"
#include "lasernet/kernels/reference.h"
#include "require.h"

namespace lasernet::kernels {
namespace {

using Index = std::int64_t;

detail::BrgemmConvProblem problem_of(const ConvLayer& layer) {
  const ConvTranspose2dShape& w = layer.window;
  detail::BrgemmConvProblem p;
  p.transposed = layer.transposed;
  p.in_c = w.in_channels, p.in_h = w.in_h, p.in_w = w.in_w;
  p.out_c = w.out_channels, p.out_h = layer.out_h(), p.out_w = layer.out_w();
  p.kernel_h = w.kernel_h, p.kernel_w = w.kernel_w;
  p.stride_h = w.stride_h, p.stride_w = w.stride_w;
  p.pad_h = w.pad_h, p.pad_w = w.pad_w;
  return p;
}

bool is_empty(const ConvLayer& layer) {
  return layer.window.out_channels == 0 || layer.out_h() <= 0 || layer.out_w() <= 0;
}

void check_tensors(const ConvLayer& layer, const ConvTensors& t, const char* name) {
  const ConvTranspose2dShape& w = layer.window;
  detail::require(t.output != nullptr && (t.input != nullptr || w.in_channels * w.in_h * w.in_w == 0), name,
                  "input or output is null");
}

// An implementation writes its activation type or fp32; an int8 one also s8.
void check_output_dtype(const ConvTensors& t, DType activations, const char* name) {
  const bool signed_int8 = activations == DType::kU8 && t.output_dtype == DType::kS8;
  detail::require(t.output_dtype == activations || t.output_dtype == DType::kF32 || signed_int8, name, [&] {
    return std::string("cannot write ") + dtype_name(t.output_dtype) + " output from " + dtype_name(activations) +
           " activations";
  });
}

void check_strides(const ConvLayer& layer, const ConvTensors& t, const char* name) {
  const ConvTranspose2dShape& w = layer.window;
  detail::require(t.input_stride >= w.in_channels && t.output_stride >= w.out_channels &&
                      (t.residual == nullptr || t.residual_stride >= w.out_channels),
                  name, [&] {
                    return "NHWC pixel strides (input " + std::to_string(t.input_stride) + ", output " +
                           std::to_string(t.output_stride) + ", residual " + std::to_string(t.residual_stride) +
                           ") smaller than the channels (" + std::to_string(w.in_channels) + " in, " +
                           std::to_string(w.out_channels) + " out)";
                  });
}

// Weights as given, then the bias (zeros when there is none): what the NCHW GEMM and the
// reference read.
std::size_t weights_and_bias_floats(const ConvLayer& layer) {
  return layer.weight_floats() + static_cast<std::size_t>(layer.window.out_channels);
}

void pack_weights_and_bias(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
  const std::size_t n = layer.weight_floats();
  std::copy(weight, weight + n, packed);
  float* packed_bias = packed + n;
  const Index out_c = layer.window.out_channels;
  if (bias != nullptr) {
    std::copy(bias, bias + out_c, packed_bias);
  } else {
    std::fill(packed_bias, packed_bias + out_c, 0.0f);
  }
}

std::size_t no_workspace(const ConvLayer&, int) { return 0; }

// --- batch-reduce GEMM over NHWC (brgemm_conv_xsimd.cpp) ---

bool brgemm_applies(const ConvLayer& layer) {
  return layer.window.batch == 1 && layer.window.kernel_h * layer.window.kernel_w <= detail::kBrgemmMaxTaps;
}

template <std::size_t (*PackedFloats)(const detail::BrgemmConvProblem&)>
std::size_t brgemm_packed(const ConvLayer& layer) {
  return PackedFloats(problem_of(layer));
}

template <void (*Pack)(const detail::BrgemmConvProblem&, const float*, const float*, float*)>
void brgemm_pack(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
  Pack(problem_of(layer), weight, bias, packed);
}

detail::BrgemmConvArgs brgemm_args(const float* packed, const ConvTensors& t) {
  detail::BrgemmConvArgs args;
  args.input = t.input, args.input_stride = t.input_stride;
  args.packed = packed;
  args.residual = t.residual, args.residual_stride = t.residual_stride;
  args.residual_dtype = t.residual_dtype;
  args.relu = t.relu;
  args.output = t.output, args.output_stride = t.output_stride;
  args.output_dtype = t.output_dtype;
  return args;
}

template <void (*Conv)(const detail::BrgemmConvProblem&, const detail::BrgemmConvArgs&, int), DType Activations>
void brgemm_run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float*, std::size_t,
                int num_threads) {
  layer.validate();
  if (is_empty(layer)) return;
  check_tensors(layer, t, "brgemm");
  check_strides(layer, t, "brgemm");
  check_output_dtype(t, Activations, "brgemm");
  Conv(problem_of(layer), brgemm_args(packed, t), num_threads);
}

// --- the int8 batch-reduce GEMM over NHWC (brgemm_conv_int8.cpp, brgemm_conv_neon_dotprod.cpp) ---

using Int8Pack = void (*)(const detail::BrgemmConvProblem&, const float*, const float*, const float*, const float*,
                          const float*, float*);

template <Int8Pack Pack>
void int8_pack(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
  const ConvQuantization& q = layer.quantization;
  const Index in_c = layer.window.in_channels, out_c = layer.window.out_channels;
  detail::require_scales(q.input, in_c, "brgemm int8", "input");
  if (q.residual != nullptr) detail::require_scales(q.residual, out_c, "brgemm int8", "residual");
  if (q.output != nullptr) detail::require_scales(q.output, out_c, "brgemm int8", "output");
  std::vector<float> integers(layer.weight_floats());
  std::vector<float> scales(static_cast<std::size_t>(out_c));
  quantize_conv_weights(layer, weight, q.input, integers.data(), scales.data());
  Pack(problem_of(layer), integers.data(), bias, scales.data(), q.residual, q.output, packed);
}

template <void (*Conv)(const detail::BrgemmConvProblem&, const detail::BrgemmConvArgs&, int)>
void int8_run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float*, std::size_t, int num_threads) {
  layer.validate();
  if (is_empty(layer)) return;
  check_tensors(layer, t, "brgemm int8");
  check_strides(layer, t, "brgemm int8");
  check_output_dtype(t, DType::kU8, "brgemm int8");
  if (t.residual != nullptr) {
    detail::require(t.residual_dtype == DType::kU8 || t.residual_dtype == DType::kS8, "brgemm int8", [&] {
      return std::string("the residual is ") + dtype_name(t.residual_dtype) + ", expected u8 or s8";
    });
    detail::require(layer.quantization.residual != nullptr, "brgemm int8",
                    "a residual is given but the layer was packed without residual scales");
  }
  detail::require(t.output_dtype == DType::kF32 || layer.quantization.output != nullptr, "brgemm int8",
                  "a quantized output is asked for but the layer was packed without output scales");
  Conv(problem_of(layer), brgemm_args(packed, t), num_threads);
}

// --- the SGEMM over NCHW (conv2d.h, conv_transpose2d.h) ---

bool gemm_applies(const ConvLayer& layer) { return layer.window.batch == 1; }

std::size_t gemm_workspace(const ConvLayer& layer, int num_threads) {
  return layer.transposed ? conv_transpose2d_workspace_floats(layer.window, num_threads)
                          : conv2d_workspace_floats(layer.conv_shape(), num_threads);
}

void gemm_run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float* workspace,
              std::size_t workspace_floats, int num_threads) {
  layer.validate();
  if (is_empty(layer)) return;
  check_tensors(layer, t, "gemm");
  check_output_dtype(t, DType::kF32, "gemm");
  ConvEpilogue e;
  e.bias = packed + layer.weight_floats();
  e.residual = static_cast<const float*>(t.residual);
  e.relu = t.relu;
  const float* input = static_cast<const float*>(t.input);
  float* output = static_cast<float*>(t.output);
  if (layer.transposed) {
    conv_transpose2d(layer.window, input, packed, e, {output}, workspace, workspace_floats, num_threads);
  } else {
    conv2d(layer.conv_shape(), input, packed, e, {output}, workspace, workspace_floats, num_threads);
  }
}

// --- the plain loops over NHWC ---

void reference_run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float*, std::size_t, int) {
  layer.validate();
  if (is_empty(layer)) return;
  check_tensors(layer, t, "reference");
  check_strides(layer, t, "reference");
  check_output_dtype(t, DType::kF32, "reference");
  reference::conv_nhwc(layer, DType::kF32, packed, packed + layer.weight_floats(), t);
}

const std::vector<ConvImplementation> kImplementations = {
#if defined(__aarch64__)
    // Every core with I8MM has DotProd, so withholding dotprod withholds both int8 tiles.
    {"brgemm:neon_i8mm", Layout::kNhwc, DType::kU8, kNeonFeatures | kFeatureDotProd | kFeatureI8mm, brgemm_applies,
     brgemm_packed<detail::neon_i8mm::brgemm_packed_floats>, int8_pack<detail::neon_i8mm::brgemm_pack>, no_workspace,
     int8_run<detail::neon_i8mm::brgemm_conv>},
    {"brgemm:neon_dotprod", Layout::kNhwc, DType::kU8, kNeonFeatures | kFeatureDotProd, brgemm_applies,
     brgemm_packed<detail::neon_dotprod::brgemm_packed_floats>, int8_pack<detail::neon_dotprod::brgemm_pack>,
     no_workspace, int8_run<detail::neon_dotprod::brgemm_conv>},
    {"brgemm:neon_bf16", Layout::kNhwc, DType::kBf16, kNeonFeatures | kFeatureBf16, brgemm_applies,
     brgemm_packed<detail::neon_bf16::brgemm_packed_floats>, brgemm_pack<detail::neon_bf16::brgemm_pack>, no_workspace,
     brgemm_run<detail::neon_bf16::brgemm_conv, DType::kBf16>},
    {"brgemm:neon", Layout::kNhwc, DType::kF32, kNeonFeatures, brgemm_applies,
     brgemm_packed<detail::neon::brgemm_packed_floats>, brgemm_pack<detail::neon::brgemm_pack>, no_workspace,
     brgemm_run<detail::neon::brgemm_conv, DType::kF32>},
#else
    {"brgemm:avx512_vnni", Layout::kNhwc, DType::kU8, kAvx512Features | kFeatureAvx512Vnni, brgemm_applies,
     brgemm_packed<detail::avx512_vnni::brgemm_packed_floats>, int8_pack<detail::avx512_vnni::brgemm_pack>,
     no_workspace, int8_run<detail::avx512_vnni::brgemm_conv>},
    {"brgemm:avx512_bf16", Layout::kNhwc, DType::kBf16, kAvx512Features | kFeatureAvx512Bf16, brgemm_applies,
     brgemm_packed<detail::avx512_bf16::brgemm_packed_floats>, brgemm_pack<detail::avx512_bf16::brgemm_pack>,
     no_workspace, brgemm_run<detail::avx512_bf16::brgemm_conv, DType::kBf16>},
    {"brgemm:avx512", Layout::kNhwc, DType::kF32, kAvx512Features, brgemm_applies,
     brgemm_packed<detail::avx512::brgemm_packed_floats>, brgemm_pack<detail::avx512::brgemm_pack>, no_workspace,
     brgemm_run<detail::avx512::brgemm_conv, DType::kF32>},
    {"brgemm:avx2", Layout::kNhwc, DType::kF32, kAvx2Features, brgemm_applies,
     brgemm_packed<detail::avx2::brgemm_packed_floats>, brgemm_pack<detail::avx2::brgemm_pack>, no_workspace,
     brgemm_run<detail::avx2::brgemm_conv, DType::kF32>},
#endif
    {"gemm", Layout::kNchw, DType::kF32, 0, gemm_applies, weights_and_bias_floats, pack_weights_and_bias,
     gemm_workspace, gemm_run},
    {"reference", Layout::kNhwc, DType::kF32, 0, gemm_applies, weights_and_bias_floats, pack_weights_and_bias,
     no_workspace, reference_run},
};

}  // namespace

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

const std::vector<ConvImplementation>& conv_implementations() { return kImplementations; }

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

bool usable(const ConvImplementation& impl, const ConvLayer& layer) {
  return (active_features() & impl.features) == impl.features && impl.applies(layer);
}

const ConvImplementation& choose_conv_implementation(const ConvLayer& layer, DType activations, const Layout* layout) {
  std::string lacking;
  for (const ConvImplementation& impl : kImplementations) {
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
