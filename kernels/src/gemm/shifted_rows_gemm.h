#pragma once
// SGEMM for a stride-1 convolution read in place from a zero-padded copy of its input: row
// kk = (channel, ky, kx) of the im2col matrix is that padded plane shifted by ky rows and kx
// columns, when output pixels are numbered over the padded width. No block of B is ever packed.
// Internal to the kernels: conv2d is its caller.

#include <cstddef>
#include <cstdint>

#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/gemm.h"

namespace lasernet::kernels::detail {

// `padded` holds in_channels planes of padded_h x padded_w floats (the input with its zero border)
// and then shifted_rows_tail_floats(kernel_w) zeros, so that a tile of the last virtual columns,
// shifted by the last tap, stays inside the buffer.
struct ShiftedRowsSource {
  const float* padded = nullptr;
  std::int64_t padded_h = 0, padded_w = 0;
  std::int64_t kernel_h = 1, kernel_w = 1;
  std::int64_t out_h() const { return padded_h - kernel_h + 1; }
  std::int64_t out_w() const { return padded_w - kernel_w + 1; }
  // Columns of the GEMM: output rows padded_w wide, whose last kernel_w - 1 pixels are discarded.
  std::int64_t virtual_columns() const { return out_h() * padded_w; }
  std::int64_t plane() const { return padded_h * padded_w; }
};

// Floats past the planes: a cache line more than the widest register tile (48 columns on AVX-512),
// plus the last tap's column shift.
inline std::int64_t shifted_rows_tail_floats(std::int64_t kernel_w) { return 64 + kernel_w; }

// Floats of workspace sgemm_shifted_rows needs, whichever ISA is active.
std::size_t shifted_rows_workspace_floats(std::int64_t m, std::int64_t virtual_columns, std::int64_t k,
                                          int num_threads);

// C = A * B over the valid output pixels, then the epilogue; C and the residual are indexed by
// output pixel (oy * out_w + ox), as for any convolution. args.b and args.ldb are not read; args.k
// must be in_channels * kernel_h * kernel_w and args.n out_h * out_w.
void sgemm_shifted_rows(const GemmArgs& args, const ShiftedRowsSource& b, float* workspace,
                        std::size_t workspace_floats, int num_threads);

}  // namespace lasernet::kernels::detail
