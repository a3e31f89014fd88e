#pragma once
// The implementations of a convolution layer, best first, the way oneDNN's implementation list
// works: a caller (the engine, once per layer at load) takes the first whose requirements hold,
// packs the layer's weights once in the layout that implementation reads, and runs it on every
// inference. Each variant's file exports its descriptor, named by algorithm, activation type,
// tile and ISA (brgemm_f32_6x64_avx512); kernels/src/conv_implementation_list.cpp orders them.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_transpose2d.h"
#include "lasernet/kernels/dtype.h"
#include "lasernet/kernels/isa.h"

namespace lasernet::kernels {

// How a one-sample activation is laid out. NCHW: channel planes one after the other. NHWC: element
// (y, x, c) at data[(y * width + x) * pixel_stride + c], where pixel_stride >= channels makes a
// channel slice of a wider tensor (a concatenation written in place).
enum class Layout { kNchw, kNhwc };

const char* layout_name(Layout layout);

// What one unit of each channel of the quantized tensors of an int8 convolution is worth: its
// u8 input (in_channels scales), its residual, u8 or s8, and its u8 or s8 output (out_channels
// each). Per channel, as a convolution lets a scale per input channel be folded into the weights
// before they are quantized. Read only by int8 implementations, which pack them and refuse one
// they need that is missing, not finite or not positive.
struct ConvQuantization {
  const float* input = nullptr;
  const float* residual = nullptr;
  const float* output = nullptr;
};

// A convolution or a transposed convolution of one sample (window.batch must be 1).
struct ConvLayer {
  bool transposed = false;
  ConvTranspose2dShape window;  // output_pad_* is used only when transposed
  ConvQuantization quantization;

  std::int64_t out_h() const;
  std::int64_t out_w() const;
  Conv2dShape conv_shape() const;
  // [out_c, in_c, kh, kw] for a convolution, [in_c, out_c, kh, kw] transposed.
  std::size_t weight_floats() const;
  // Throws std::invalid_argument naming the first impossible field.
  void validate() const;
};

// What one run reads and writes. The input and the residual are of the implementation's activation
// type (an int8 implementation's residual u8 or s8, residual_dtype); the output is of that type
// or fp32 (output_dtype), an int8 one's u8, s8 or fp32. The strides are NHWC pixel strides in
// elements; NCHW implementations read and write dense planes and ignore them.
struct ConvTensors {
  const void* input = nullptr;
  std::int64_t input_stride = 0;
  const void* residual = nullptr;  // added before the ReLU, or null
  std::int64_t residual_stride = 0;
  DType residual_dtype = DType::kF32;
  bool relu = false;
  void* output = nullptr;
  std::int64_t output_stride = 0;
  DType output_dtype = DType::kF32;
};

struct ConvImplementation {
  const char* name;  // algorithm, ISA and, below fp32, precision, for describe_steps and profiles
  Layout layout;
  // What the input holds, and the weights are rounded to when packed (u8: s8 weights, quantized
  // per output channel); the output is of this type or fp32. Accumulation is fp32 (s32 for u8).
  DType activations;
  CpuFeatures features;  // what the CPU must have and the ISA limit and feature mask allow
  bool (*applies)(const ConvLayer& layer);
  // The weights and bias (null: none) in the layout run() reads, written once by pack(), in 4-byte
  // units (a bf16 implementation's weights take half a unit each; its bias stays fp32).
  std::size_t (*packed_floats)(const ConvLayer& layer);
  void (*pack)(const ConvLayer& layer, const float* weight, const float* bias, float* packed);
  std::size_t (*workspace_floats)(const ConvLayer& layer, int num_threads);
  // Allocates nothing; the result does not depend on num_threads.
  void (*run)(const ConvLayer& layer, const float* packed, const ConvTensors& tensors, float* workspace,
              std::size_t workspace_floats, int num_threads);
};

// Which algorithm 3x3 stride-1 convolutions take. kAuto: Winograd F(4x4, 3x3) where its cost model
// (kernels/src/winograd/winograd_f4x3.h) expects it to beat the direct kernel on this CPU, the
// direct kernel elsewhere; kDirect: never Winograd; kWinograd: wherever it applies. Read once from
// LASERNET_CONV (auto, direct or winograd; anything else is refused by name, as std::
// invalid_argument, at the first choice of an implementation); set_conv_algorithm overrides it.
// The engine chooses when a network loads, so a change takes effect at the next load. Tests and
// benchmarks force one; a user has no need to.
enum class ConvAlgorithm { kAuto, kDirect, kWinograd };
ConvAlgorithm conv_algorithm();
void set_conv_algorithm(ConvAlgorithm algorithm);
// "auto", "direct" or "winograd"; throws std::invalid_argument naming the text otherwise.
ConvAlgorithm parse_conv_algorithm(const std::string& text);
const char* conv_algorithm_name(ConvAlgorithm algorithm);

// Every implementation, best first. The fp32 ones end with a plain-loop reference that applies to
// everything; a bf16 one needs AVX512-BF16 and an int8 one AVX512-VNNI (there is no slow bf16 or
// int8 path to fall back on: the engine refuses the precision by name instead, and their
// reference twins are reference::conv_nhwc and reference::conv_nhwc_int8, for tests).
const std::vector<ConvImplementation>& conv_implementations();

// Whether active_features() include all of `impl`'s and it applies to `layer`.
bool usable(const ConvImplementation& impl, const ConvLayer& layer);

// The first usable implementation with `activations` of `layout` (or of any layout when `layout`
// is null). Needs only the layer's channels and window, not its input size, so the engine chooses
// before it knows one. Throws std::invalid_argument if none is usable, naming the CPU features the
// candidates lack (the fp32 reference takes any one-sample layer).
const ConvImplementation& choose_conv_implementation(const ConvLayer& layer, DType activations = DType::kF32,
                                                     const Layout* layout = nullptr);

// The symmetric per-output-channel quantization the int8 implementations pack, of the weights
// times the input's per-channel scales (input_scales, in_channels of them; null: 1), which is
// what the u8 input's integers are multiplied by: channel co's scale is max |w * s_ci| / 127 over
// its weights (1 for a channel of zeros), and each becomes kernels::quantize(w * s_ci, 1 / scale,
// s8), an integer in [-127, 127], written as a float into `integers` (laid out as `weight`).
// scales has window.out_channels entries.
void quantize_conv_weights(const ConvLayer& layer, const float* weight, const float* input_scales, float* integers,
                           float* scales);

}  // namespace lasernet::kernels
