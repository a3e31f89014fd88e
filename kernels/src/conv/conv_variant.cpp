#include "conv/conv_variant.h"

#include <algorithm>
#include <string>
#include <vector>

#include "cpu/require.h"

namespace lasernet::kernels::detail {
namespace {

using Index = std::int64_t;

// An implementation writes its activation type or fp32; an int8 one also s8.
void check_output_dtype(const ConvTensors& t, DType activations, const char* name) {
  const bool signed_int8 = activations == DType::kU8 && t.output_dtype == DType::kS8;
  require(t.output_dtype == activations || t.output_dtype == DType::kF32 || signed_int8, name, [&] {
    return std::string("cannot write ") + dtype_name(t.output_dtype) + " output from " + dtype_name(activations) +
           " activations";
  });
}

void check_int8_tensors(const ConvLayer& layer, const ConvTensors& t, const char* name) {
  if (t.residual != nullptr) {
    require(t.residual_dtype == DType::kU8 || t.residual_dtype == DType::kS8, name,
            [&] { return std::string("the residual is ") + dtype_name(t.residual_dtype) + ", expected u8 or s8"; });
    require(layer.quantization.residual != nullptr, name,
            "a residual is given but the layer was packed without residual scales");
  }
  require(t.output_dtype == DType::kF32 || layer.quantization.output != nullptr, name,
          "a quantized output is asked for but the layer was packed without output scales");
}

// Index-sized entries of one thread's tap tables (brgemm_driver.h's RowRunner), rounded up to a
// cache line so that no two threads write one.
Index tap_table_entries(const ConvLayer& layer) {
  const Index kh = layer.window.kernel_h, kw = layer.window.kernel_w;
  const Index entries = 2 * kh + 2 * kw + 4 * kh * kw;
  return (entries + 7) / 8 * 8;
}

}  // namespace

BrgemmConvProblem problem_of(const ConvLayer& layer) {
  const ConvTranspose2dShape& w = layer.window;
  BrgemmConvProblem p;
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

bool one_sample(const ConvLayer& layer) { return layer.window.batch == 1; }

std::size_t brgemm_workspace_floats(const ConvLayer& layer, int num_threads) {
  const Index floats_per_entry = static_cast<Index>(sizeof(Index) / sizeof(float));
  return static_cast<std::size_t>(tap_table_entries(layer) * floats_per_entry * std::max(num_threads, 1));
}

std::size_t no_workspace(const ConvLayer&, int) { return 0; }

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

bool check_run(const ConvLayer& layer, const ConvTensors& t, DType activations, Layout layout, const char* name) {
  layer.validate();
  if (is_empty(layer)) return false;
  const ConvTranspose2dShape& w = layer.window;
  require(t.output != nullptr && (t.input != nullptr || w.in_channels * w.in_h * w.in_w == 0), name,
          "input or output is null");
  if (layout == Layout::kNhwc) {
    require(t.input_stride >= w.in_channels && t.output_stride >= w.out_channels &&
                (t.residual == nullptr || t.residual_stride >= w.out_channels),
            name, [&] {
              return "NHWC pixel strides (input " + std::to_string(t.input_stride) + ", output " +
                     std::to_string(t.output_stride) + ", residual " + std::to_string(t.residual_stride) +
                     ") smaller than the channels (" + std::to_string(w.in_channels) + " in, " +
                     std::to_string(w.out_channels) + " out)";
            });
  }
  check_output_dtype(t, activations, name);
  if (activations == DType::kU8) check_int8_tensors(layer, t, name);
  return true;
}

bool check_brgemm_run(const ConvLayer& layer, const ConvTensors& t, DType activations, const char* name,
                      const float* workspace, std::size_t workspace_floats, int num_threads) {
  if (!check_run(layer, t, activations, Layout::kNhwc, name)) return false;
  require(num_threads >= 1, name, [&] { return "num_threads " + std::to_string(num_threads) + " < 1"; });
  require_workspace(workspace, workspace_floats, brgemm_workspace_floats(layer, num_threads), name);
  return true;
}

BrgemmConvArgs brgemm_args(const ConvLayer& layer, const float* packed, const ConvTensors& t, float* workspace) {
  BrgemmConvArgs args;
  args.input = t.input, args.input_stride = t.input_stride;
  args.packed = packed;
  args.residual = t.residual, args.residual_stride = t.residual_stride;
  args.residual_dtype = t.residual_dtype;
  args.relu = t.relu;
  args.output = t.output, args.output_stride = t.output_stride;
  args.output_dtype = t.output_dtype;
  args.tap_tables = workspace;
  args.tap_table_entries = tap_table_entries(layer);
  return args;
}

void pack_brgemm_int8(const ConvLayer& layer, const float* weight, const float* bias, BrgemmInt8Pack pack,
                      float* packed) {
  const ConvQuantization& q = layer.quantization;
  const Index in_c = layer.window.in_channels, out_c = layer.window.out_channels;
  require_scales(q.input, in_c, "brgemm int8", "input");
  if (q.residual != nullptr) require_scales(q.residual, out_c, "brgemm int8", "residual");
  if (q.output != nullptr) require_scales(q.output, out_c, "brgemm int8", "output");
  std::vector<float> integers(layer.weight_floats());
  std::vector<float> scales(static_cast<std::size_t>(out_c));
  quantize_conv_weights(layer, weight, q.input, integers.data(), scales.data());
  pack(problem_of(layer), integers.data(), bias, scales.data(), q.residual, q.output, packed);
}

}  // namespace lasernet::kernels::detail
