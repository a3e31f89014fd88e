#pragma once
// Winograd F(4x4, 3x3) convolution (Lavin and Gray, "Fast Algorithms for Convolutional Neural
// Networks", 2016) over NHWC activations: a 6x6 tile of the input d gives a 4x4 tile of the output
//   Y = A^T [ sum over input channels of (G g G^T) . (B^T d B) ] A
// with 36 multiplications per input-output channel pair where a direct 3x3 convolution needs 144.
// Per block of tiles, the input transform writes V[point][tile][in channel]; then per block of
// output channels a GEMM per point of the 36 multiplies V by the weights transformed at load,
// U[point][in channel][out channel], into M[point][tile][out channel], and the output transform
// writes Y with the epilogue (bias, residual, ReLU) into the output's NHWC pixels. The per-ISA
// file (winograd_f32_xsimd.cpp) has the transforms and runs the batch-reduce GEMM's fp32 tile
// (brgemm_f32_tile.h) over V; this header has the matrices and the layout the ISAs share.

#include <cstddef>
#include <cstdint>

#include "brgemm/brgemm_driver.h"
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
// input channel: the input transform's two passes, each a sum of up to 6 terms, one of them a
// product, in any order (6 each), U rounded once to float (1), the output transform's two passes
// (12), the bias and the residual (2). An fp32
// implementation's error is then within gamma_(in_channels + kPathRoundings) times the same
// computation on absolute values (Higham, "Accuracy and Stability of Numerical Algorithms",
// section 3.5: the bound of a product composes its factors'), which the reference computes
// (reference::winograd_f4x3_error_bound).
inline constexpr int kPathRoundings = 27;

// One 3x3 stride-1 convolution of a one-sample NHWC input (pixel strides as ConvTensors').
struct Problem {
  Index in_c = 0, in_h = 0, in_w = 0;
  Index out_c = 0, out_h = 0, out_w = 0;
  Index pad_h = 0, pad_w = 0;
  Index tiles_h() const { return (out_h + kOutputTile - 1) / kOutputTile; }
  Index tiles_w() const { return (out_w + kOutputTile - 1) / kOutputTile; }
  Index tiles() const { return tiles_h() * tiles_w(); }
};

Problem problem_of(const ConvLayer& layer);

// What an ISA's implementation blocks by: `lanes` floats a vector, `block` output channels per
// GEMM tile (its widest), `rows` tiles per GEMM tile at that width, and the floats of V and M that
// one thread's block of tiles may take (its share of the L2 cache).
struct Blocking {
  Index lanes = 0, block = 0, rows = 0, working_set_floats = 0;
};

// Where everything of one layer lives for one ISA.
//   packed: U, per point, per block of output channels, [in_c][block width] (the last block is
//     out_c rounded up to whole vectors, so a 48-channel layer multiplies no padding on AVX-512),
//     then the bias padded to whole vectors, then `block` zeros (the GEMM tile's starting
//     accumulators: the bias is added after the output transform).
//   workspace, per thread: V [point][tile][in_c padded to whole vectors] for the block of tiles,
//     then M [point][tile][block] for one block of output channels, each 64-byte aligned.
struct Plan {
  Index in_c = 0, out_c = 0, in_padded = 0, out_padded = 0, block = 0;
  Index tiles_per_block = 0;  // a multiple of Blocking::rows, the same for any thread count

  Index blocks() const { return brgemm::ceil_div(out_padded, block); }
  Index block_width(Index b) const { return out_padded - b * block < block ? out_padded - b * block : block; }
  Index u_offset(Index point, Index b) const { return point * in_c * out_padded + b * block * in_c; }
  Index bias_offset() const { return kPoints * in_c * out_padded; }
  Index zeros_offset() const { return bias_offset() + out_padded; }
  Index packed_floats() const { return zeros_offset() + block; }
  Index v_floats() const { return kPoints * tiles_per_block * in_padded; }
  Index m_floats() const { return kPoints * tiles_per_block * block; }
  Index workspace_per_thread() const { return brgemm::round_up(v_floats() + m_floats(), 16); }
  std::size_t workspace_floats(int num_threads) const {
    return static_cast<std::size_t>(workspace_per_thread() * std::max(num_threads, 1));
  }
};

Plan plan_of(const ConvLayer& layer, const Blocking& blocking);

struct Args {
  const float* input = nullptr;
  Index input_stride = 0;
  const float* packed = nullptr;
  const float* residual = nullptr;
  Index residual_stride = 0;
  bool relu = false;
  float* output = nullptr;
  Index output_stride = 0;
  float* workspace = nullptr;  // workspace_per_thread floats per thread
};

// Whether Winograd applies to the layer (3x3, stride 1, one sample, not transposed) and, under
// ConvAlgorithm::kAuto, whether the cost model expects it to beat the direct kernel there: each
// ISA's model is the fewest channels, on the narrower side of the layer, at which its Winograd
// measured faster than its direct kernel (winograd_f32_xsimd.cpp says where): below, the
// transforms' work per channel is not paid back by the GEMM's fewer multiplications.
bool applies(const ConvLayer& layer, Index min_channels);

void pack(const ConvLayer& layer, const Blocking& blocking, const float* weight, const float* bias, float* packed);

std::size_t workspace_floats(const ConvLayer& layer, const Blocking& blocking, int num_threads);

// Checks a run (check_run's checks, the thread count and the workspace `plan` needs) and fills
// the arguments; false when the layer has nothing to compute.
bool prepare_run(const ConvLayer& layer, const Plan& plan, const float* packed, const ConvTensors& tensors,
                 float* workspace, std::size_t workspace_floats, int num_threads, Args& args);

}  // namespace lasernet::kernels::detail::winograd
