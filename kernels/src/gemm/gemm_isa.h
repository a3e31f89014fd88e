#pragma once
// Entry points of the per-ISA GEMM translation units; gemm.cpp dispatches among them.

#include <cstddef>
#include <cstdint>

#include "im2col_gemm.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/gemm.h"
#include "shifted_rows_gemm.h"

#define LASERNET_DECLARE_GEMM_ISA(isa)                                                                     \
  namespace lasernet::kernels::detail::isa {                                                               \
  std::size_t gemm_workspace_floats(std::int64_t m, std::int64_t n, std::int64_t k, int threads);          \
  void gemm(const GemmArgs& args, float* workspace, int threads);                                          \
  void im2col_gemm(const GemmArgs& args, const Im2colSource& b, float* workspace, int threads);            \
  std::size_t shifted_rows_workspace_floats(std::int64_t m, std::int64_t virtual_columns, std::int64_t k,  \
                                            int threads);                                                  \
  void shifted_rows_gemm(const GemmArgs& args, const ShiftedRowsSource& b, float* workspace, int threads); \
  }

LASERNET_DECLARE_GEMM_ISA(scalar)
#if defined(__aarch64__)
LASERNET_DECLARE_GEMM_ISA(neon)
#else
LASERNET_DECLARE_GEMM_ISA(avx2)
LASERNET_DECLARE_GEMM_ISA(avx512)
#endif

#undef LASERNET_DECLARE_GEMM_ISA
