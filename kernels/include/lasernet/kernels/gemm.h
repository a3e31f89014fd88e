#pragma once

#include <cstddef>
#include <cstdint>

namespace lasernet::kernels {

// Applied to every element of C once the product is complete, in this order:
// c = product + bias[row] + residual[row, col], then max(c, 0) when relu is set.
struct GemmEpilogue {
  const float* bias = nullptr;      // M values, or null
  const float* residual = nullptr;  // M x N, row-major with leading dimension ldr, or null
  std::int64_t ldr = 0;
  bool relu = false;
};

// C (M x N, row-major) = op(A) (M x K) * op(B) (K x N), then the epilogue.
// op(A) is A itself (row-major M x K, leading dimension lda) or, with trans_a, the transpose of a
// row-major K x M matrix; likewise for B. C must not overlap A, B or the residual.
struct GemmArgs {
  std::int64_t m = 0, n = 0, k = 0;
  const float* a = nullptr;
  std::int64_t lda = 0;
  bool trans_a = false;
  const float* b = nullptr;
  std::int64_t ldb = 0;
  bool trans_b = false;
  float* c = nullptr;
  std::int64_t ldc = 0;
  GemmEpilogue epilogue;
};

// Floats of workspace sgemm needs for these sizes and thread count, whichever ISA is active.
std::size_t sgemm_workspace_floats(std::int64_t m, std::int64_t n, std::int64_t k, int num_threads);

// Packed, cache-blocked SGEMM on `num_threads` OpenMP threads, using the active ISA. Allocates
// nothing: the caller provides at least sgemm_workspace_floats() floats, 64-byte aligned.
// Throws std::invalid_argument on inconsistent arguments or a too-small workspace. The result
// for a given ISA does not depend on the thread count.
void sgemm(const GemmArgs& args, float* workspace, std::size_t workspace_floats, int num_threads);

// Throws std::invalid_argument naming the first inconsistent field of `args`.
void validate_gemm_args(const GemmArgs& args);

}  // namespace lasernet::kernels
