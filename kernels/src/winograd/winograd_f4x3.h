#pragma once
// Winograd F(4x4, 3x3) convolution (Lavin and Gray, "Fast Algorithms for Convolutional Neural
// Networks", 2016) over NHWC activations: a 6x6 tile of the input d gives a 4x4 tile of the output
//   Y = A^T [ sum over input channels of (G g G^T) . (B^T d B) ] A
// with 36 multiplications per input-output channel pair where a direct 3x3 convolution needs 144.
// Per block of tiles, the input transform writes V[point][tile][in channel], a GEMM per point of
// the 36 multiplies it by the weights transformed at load, U[point][in channel][out channel], into
// M[point][tile][out channel], and the output transform writes Y with the epilogue (bias, residual,
// ReLU) into the output's NHWC pixels. The per-ISA file (winograd_f32_xsimd.cpp) has the
// transforms and the GEMM; this header the matrices, the problem and what the descriptor shares.

#include <cstddef>
#include <cstdint>

#include "lasernet/kernels/conv_implementations.h"

namespace lasernet::kernels::detail::winograd {

using Index = std::int64_t;

inline constexpr int kOutputTile = 4;  // m: output pixels per tile side
inline constexpr int kInputTile = 6;   // m + r - 1: input pixels per tile side
inline constexpr int kPoints = kInputTile * kInputTile;

// The transforms of F(4, 3), Lavin and Gray's. B^T and A^T have small integers (exact in float);
// G has 1/4, 1/6, 1/12 and 1/24, so U is computed in double at load and rounded once.
inline constexpr double kBt[6][6] = {
    {4, 0, -5, 0, 1, 0},  {0, -4, -4, 1, 1, 0}, {0, 4, -4, -1, 1, 0},
    {0, -2, -1, 2, 1, 0}, {0, 2, -1, -2, 1, 0}, {0, 4, 0, -5, 0, 1},
};
inline constexpr double kG[6][3] = {
    {1.0 / 4, 0, 0},
    {-1.0 / 6, -1.0 / 6, -1.0 / 6},
    {-1.0 / 6, 1.0 / 6, -1.0 / 6},
    {1.0 / 24, 1.0 / 12, 1.0 / 6},
    {1.0 / 24, -1.0 / 12, 1.0 / 6},
    {0, 0, 1},
};
inline constexpr double kAt[4][6] = {
    {1, 1, 1, 1, 1, 0},
    {0, 1, -1, 2, -2, 0},
    {0, 1, 1, 4, 4, 0},
    {0, 1, -1, 8, -8, 1},
};

// Roundings on the longest path from an input or a weight to an output, besides the GEMM's one per
// input channel: the input transform's two passes of up to 6 terms each (12), U rounded once to
// float (1), the output transform's two passes (12), the bias and the residual (2). An fp32
// implementation's error is then within gamma_(in_channels + kPathRoundings) times the same
// computation on absolute values (Higham, "Accuracy and Stability of Numerical Algorithms",
// section 3.5: the bound of a product composes its factors'), which the reference computes
// (reference::winograd_f4x3_error_bound).
inline constexpr int kPathRoundings = 27;

// The cost model of ConvAlgorithm::kAuto: the fewest channels on either side of a layer for which
// Winograd beats the direct kernel in this project's measurements (docs/performance.md,
// "Winograd"): below, the transforms' work per channel is not paid back by the GEMM's savings.
inline constexpr Index kMinChannels = 48;

// One 3x3 stride-1 convolution of a one-sample NHWC input (pixel strides as ConvTensors').
struct Problem {
  Index in_c = 0, in_h = 0, in_w = 0;
  Index out_c = 0, out_h = 0, out_w = 0;
  Index pad_h = 0, pad_w = 0;
  Index tiles_h() const { return (out_h + kOutputTile - 1) / kOutputTile; }
  Index tiles_w() const { return (out_w + kOutputTile - 1) / kOutputTile; }
  Index tiles() const { return tiles_h() * tiles_w(); }
};

struct Args {
  const float* input = nullptr;
  Index input_stride = 0;
  const float* packed = nullptr;  // U, then the bias padded to whole blocks
  const float* residual = nullptr;
  Index residual_stride = 0;
  bool relu = false;
  float* output = nullptr;
  Index output_stride = 0;
  float* workspace = nullptr;  // per thread: workspace_per_thread floats, 64-byte aligned
  Index workspace_per_thread = 0;
};

// What an ISA's GEMM blocks by: `rows` tiles by `block` (kVecs vectors) output channels, `lanes` a
// vector's floats, and `tiles_per_block` tiles transformed at a time (a multiple of rows).
struct Blocking {
  Index lanes = 0, block = 0, tiles_per_block = 0;
};

// Whether Winograd applies to the layer (3x3, stride 1, one sample, not transposed) and, under
// ConvAlgorithm::kAuto, whether the cost model expects it to beat the direct kernel there.
bool applies(const ConvLayer& layer);

Problem problem_of(const ConvLayer& layer);

// U per point, per block of `blocking.block` output channels, per input channel: [36][blocks][in_c]
// [block] floats, then the bias padded to whole blocks.
std::size_t packed_floats(const ConvLayer& layer, const Blocking& blocking);
void pack(const ConvLayer& layer, const Blocking& blocking, const float* weight, const float* bias, float* packed);

// Per thread: V (36 x tiles_per_block x in_c, padded to lanes) and M (36 x tiles_per_block x the
// padded out_c), 64-byte aligned.
Index workspace_per_thread(const ConvLayer& layer, const Blocking& blocking);
std::size_t workspace_floats(const ConvLayer& layer, const Blocking& blocking, int num_threads);

// Checks a run (check_run's checks, the thread count and the workspace) and fills the arguments;
// false when the layer has nothing to compute.
bool prepare_run(const ConvLayer& layer, const Blocking& blocking, const float* packed, const ConvTensors& tensors,
                 float* workspace, std::size_t workspace_floats, int num_threads, Args& args);

}  // namespace lasernet::kernels::detail::winograd
