#pragma once
// What a convolution variant's file needs to export its descriptor: a ConvImplementation whose
// name states the algorithm, the activation type, the tile and the ISA, as XNNPACK names its
// micro-kernels (brgemm_f32_6x64_avx512: a batch-reduce GEMM over fp32, tiles of 6 pixels x 64
// channels, AVX-512), listed once in conv_implementation_list.cpp.
//
// The checks and conversions declared here are defined in conv_variant.cpp, compiled with the
// architecture's baseline flags. BrgemmVariant is instantiated in files compiled with an ISA's
// flags, so it calls only those and its own ISA's entry points: an inline function that a
// baseline file also instantiated could otherwise be linked once, in its ISA-flagged copy.

#include <cstddef>

#include "brgemm/brgemm_conv.h"
#include "lasernet/kernels/conv_implementations.h"

namespace lasernet::kernels::detail {

BrgemmConvProblem problem_of(const ConvLayer& layer);

// Whether the layer has no output element.
bool is_empty(const ConvLayer& layer);

// One sample, any window: what every implementation takes.
bool one_sample(const ConvLayer& layer);

// The per-thread tap tables of brgemm_driver.h, for num_threads threads.
std::size_t brgemm_workspace_floats(const ConvLayer& layer, int num_threads);

std::size_t no_workspace(const ConvLayer& layer, int num_threads);

// The weights as given, then the bias (zeros where there is none): what the NCHW GEMM and the
// reference read.
std::size_t weights_and_bias_floats(const ConvLayer& layer);
void pack_weights_and_bias(const ConvLayer& layer, const float* weight, const float* bias, float* packed);

// Checks a run of an implementation of `activations` in `layout` (the tensors, NHWC strides, the
// output type, an int8 layer's scales), throwing std::invalid_argument that names `name` and the
// problem; false when the layer has nothing to compute.
bool check_run(const ConvLayer& layer, const ConvTensors& tensors, DType activations, Layout layout, const char* name);

// check_run for a batch-reduce GEMM, and its thread count and workspace.
bool check_brgemm_run(const ConvLayer& layer, const ConvTensors& tensors, DType activations, const char* name,
                      const float* workspace, std::size_t workspace_floats, int num_threads);

BrgemmConvArgs brgemm_args(const ConvLayer& layer, const float* packed, const ConvTensors& tensors, float* workspace);

// The per-ISA int8 packers (LASERNET_DECLARE_BRGEMM_INT8_ISA in brgemm_conv.h).
using BrgemmInt8Pack = void (*)(const BrgemmConvProblem&, const float* weight, const float* bias,
                                const float* channel_scale, const float* residual_scale, const float* output_scale,
                                float* packed);

// Quantizes the weights (quantize_conv_weights, with the layer's scales, which it checks) and packs
// them with `pack`.
void pack_brgemm_int8(const ConvLayer& layer, const float* weight, const float* bias, BrgemmInt8Pack pack,
                      float* packed);

// A batch-reduce GEMM variant's ConvImplementation around its ISA's three entry points.
template <DType Activations, auto PackedFloats, auto Pack, auto Conv>
struct BrgemmVariant {
  static std::size_t packed_floats(const ConvLayer& layer) { return PackedFloats(problem_of(layer)); }

  static void pack(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
    if constexpr (Activations == DType::kU8) {
      pack_brgemm_int8(layer, weight, bias, Pack, packed);
    } else {
      Pack(problem_of(layer), weight, bias, packed);
    }
  }

  static void run(const ConvLayer& layer, const float* packed, const ConvTensors& tensors, float* workspace,
                  std::size_t workspace_floats, int num_threads) {
    if (!check_brgemm_run(layer, tensors, Activations, "brgemm", workspace, workspace_floats, num_threads)) return;
    Conv(problem_of(layer), brgemm_args(layer, packed, tensors, workspace), num_threads);
  }

  static constexpr ConvImplementation describe(const char* name, CpuFeatures features) {
    return {name, Layout::kNhwc, Activations, features, one_sample, packed_floats, pack, brgemm_workspace_floats, run};
  }
};

}  // namespace lasernet::kernels::detail

// Defines kernels::VARIANT, the descriptor conv_implementation_list.cpp lists, from the entry
// points of namespace kernels::detail::ISA. VARIANT may be a macro (expanded first).
#define LASERNET_BRGEMM_VARIANT(variant, activations, features, isa) \
  LASERNET_BRGEMM_VARIANT_EXPANDED(variant, activations, features, isa)
#define LASERNET_BRGEMM_VARIANT_EXPANDED(variant, activations, features, isa)                           \
  namespace lasernet::kernels {                                                                         \
  extern const ConvImplementation variant;                                                              \
  const ConvImplementation variant =                                                                    \
      detail::BrgemmVariant<activations, &detail::isa::brgemm_packed_floats, &detail::isa::brgemm_pack, \
                            &detail::isa::brgemm_conv>::describe(#variant, features);                   \
  }
