#pragma once
// Batch-reduce GEMM convolution over channels-last (NHWC) activations: the per-ISA entry points
// of the variant files in this folder (brgemm_f32_xsimd.cpp, compiled once per ISA, and one file
// per low-precision tile) and the problem they share with their descriptors (conv/conv_variant.h).

#include <cstddef>
#include <cstdint>

#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels::detail {

// One convolution or transposed convolution of a one-sample NHWC input. Element (y, x, c) of an
// activation lives at data[(y * w + x) * pixel_stride + c]; a stride larger than the channel count
// is a channel slice of a wider tensor (a concatenation written in place).
struct BrgemmConvProblem {
  bool transposed = false;
  std::int64_t in_c = 0, in_h = 0, in_w = 0;
  std::int64_t out_c = 0, out_h = 0, out_w = 0;
  std::int64_t kernel_h = 1, kernel_w = 1, stride_h = 1, stride_w = 1, pad_h = 0, pad_w = 0;
};

// The input and the residual are of the kernel's element type; strides count elements.
struct BrgemmConvArgs {
  const void* input = nullptr;
  std::int64_t input_stride = 0;
  const float* packed = nullptr;  // as brgemm_pack wrote it: weights per output block, then the bias
  const void* residual = nullptr;
  std::int64_t residual_stride = 0;
  bool relu = false;
  void* output = nullptr;
  std::int64_t output_stride = 0;
  DType output_dtype = DType::kF32;
  // int8 only: the residual's type, u8 or s8 (its scales, and the output's, are packed).
  DType residual_dtype = DType::kU8;
  // The caller's workspace: per thread, tap_table_entries 8-byte entries of tap tables, so that a
  // window of any size runs without allocating.
  void* tap_tables = nullptr;
  std::int64_t tap_table_entries = 0;
};

}  // namespace lasernet::kernels::detail

#define LASERNET_DECLARE_BRGEMM_ISA(isa)                                                                       \
  namespace lasernet::kernels::detail::isa {                                                                   \
  std::size_t brgemm_packed_floats(const BrgemmConvProblem& problem);                                          \
  /* weight is [out_c, in_c, kh, kw] for a convolution, [in_c, out_c, kh, kw] transposed; bias may be null. */ \
  void brgemm_pack(const BrgemmConvProblem& problem, const float* weight, const float* bias, float* packed);   \
  void brgemm_conv(const BrgemmConvProblem& problem, const BrgemmConvArgs& args, int threads);                 \
  }

// u8 activations, s8 weights, s32 accumulation; writes u8, s8 or fp32.
// weight: the quantized weights, integers in [-127, 127] held as floats, laid out as brgemm_pack's;
// channel_scale: per output channel, what one unit of the s32 accumulator is worth;
// residual_scale, output_scale: per output channel, or null where the layer has no residual or
// no quantized output.
#define LASERNET_DECLARE_BRGEMM_INT8_ISA(isa)                                                                          \
  namespace lasernet::kernels::detail::isa {                                                                           \
  std::size_t brgemm_packed_floats(const BrgemmConvProblem& problem);                                                  \
  void brgemm_pack(const BrgemmConvProblem& problem, const float* weight, const float* bias,                           \
                   const float* channel_scale, const float* residual_scale, const float* output_scale, float* packed); \
  void brgemm_conv(const BrgemmConvProblem& problem, const BrgemmConvArgs& args, int threads);                         \
  }

#if defined(__aarch64__)
LASERNET_DECLARE_BRGEMM_ISA(neon)
// bf16 activations and weights (BFMMLA, FEAT_BF16), fp32 accumulation; writes bf16 or fp32.
LASERNET_DECLARE_BRGEMM_ISA(neon_bf16)
// SDOT (FEAT_DotProd) over the activations less 128.
LASERNET_DECLARE_BRGEMM_INT8_ISA(neon_dotprod)
// USMMLA (FEAT_I8MM) over the activations as they are, two pixels by two channels an instruction.
LASERNET_DECLARE_BRGEMM_INT8_ISA(neon_i8mm)
#else
LASERNET_DECLARE_BRGEMM_ISA(avx2)
LASERNET_DECLARE_BRGEMM_ISA(avx512)
// bf16 activations and weights (vdpbf16ps, AVX512-BF16), fp32 accumulation; writes bf16 or fp32.
LASERNET_DECLARE_BRGEMM_ISA(avx512_bf16)
// vpdpbusd (AVX512-VNNI).
LASERNET_DECLARE_BRGEMM_INT8_ISA(avx512_vnni)
#endif

#undef LASERNET_DECLARE_BRGEMM_ISA
#undef LASERNET_DECLARE_BRGEMM_INT8_ISA
