#include "lasernet/kernels/gemm.h"

#include <algorithm>
#include <cstdint>
#include <iterator>
#include <stdexcept>
#include <string>

#include "cpu/require.h"
#include "gemm_isa.h"
#include "lasernet/kernels/isa.h"

namespace lasernet::kernels {
namespace {

std::string dims(std::int64_t a, std::int64_t b) { return std::to_string(a) + " < " + std::to_string(b); }

}  // namespace

void validate_gemm_args(const GemmArgs& g) {
  detail::require(g.m >= 0 && g.n >= 0 && g.k >= 0, "sgemm", [&] {
    return "negative size m=" + std::to_string(g.m) + " n=" + std::to_string(g.n) + " k=" + std::to_string(g.k);
  });
  if (g.m == 0 || g.n == 0) return;
  detail::require(g.c != nullptr, "sgemm", "C is null");
  detail::require(g.ldc >= g.n, "sgemm", [&] { return "ldc " + dims(g.ldc, g.n) + " (n)"; });
  if (g.k > 0) {
    detail::require(g.a != nullptr, "sgemm", "A is null");
    detail::require(g.b != nullptr, "sgemm", "B is null");
    const std::int64_t a_cols = g.trans_a ? g.m : g.k, b_cols = g.trans_b ? g.k : g.n;
    detail::require(g.lda >= a_cols, "sgemm", [&] { return "lda " + dims(g.lda, a_cols); });
    detail::require(g.ldb >= b_cols, "sgemm", [&] { return "ldb " + dims(g.ldb, b_cols); });
  }
  if (g.epilogue.residual != nullptr) {
    detail::require(g.epilogue.ldr >= g.n, "sgemm",
                    [&] { return "residual ldr " + dims(g.epilogue.ldr, g.n) + " (n)"; });
  }
}

std::size_t sgemm_workspace_floats(std::int64_t m, std::int64_t n, std::int64_t k, int num_threads) {
  // The largest over all ISAs, so a workspace sized at load time stays valid if the ISA is lowered.
#if defined(__aarch64__)
  return std::max(detail::scalar::gemm_workspace_floats(m, n, k, num_threads),
                  detail::neon::gemm_workspace_floats(m, n, k, num_threads));
#else
  return std::max({detail::scalar::gemm_workspace_floats(m, n, k, num_threads),
                   detail::avx2::gemm_workspace_floats(m, n, k, num_threads),
                   detail::avx512::gemm_workspace_floats(m, n, k, num_threads)});
#endif
}

namespace {

// Checks what every GEMM entry point shares: the thread count and the workspace, of which it needs
// `needed` floats. False when there is nothing to compute.
bool check_run(const GemmArgs& args, const float* workspace, std::size_t workspace_floats, std::size_t needed,
               int num_threads) {
  detail::require(num_threads >= 1, "sgemm", [&] { return "num_threads " + std::to_string(num_threads) + " < 1"; });
  if (args.m == 0 || args.n == 0) return false;
  detail::require_workspace(workspace, workspace_floats, needed, "sgemm");
  return true;
}

// The GEMM micro-kernels, best first, each behind the CPU features it needs, as the convolution
// list is: a call takes the first whose features are active.
struct GemmKernel {
  CpuFeatures features;
  void (*gemm)(const GemmArgs&, float*, int);
  void (*im2col_gemm)(const GemmArgs&, const detail::Im2colSource&, float*, int);
  void (*shifted_rows_gemm)(const GemmArgs&, const detail::ShiftedRowsSource&, float*, int);
};

#define LASERNET_GEMM_KERNEL(features, isa) \
  GemmKernel { features, detail::isa::gemm, detail::isa::im2col_gemm, detail::isa::shifted_rows_gemm }

const GemmKernel kGemmKernels[] = {
#if defined(__aarch64__)
    LASERNET_GEMM_KERNEL(kNeonFeatures, neon),
#else
    LASERNET_GEMM_KERNEL(kAvx512Features, avx512),
    LASERNET_GEMM_KERNEL(kAvx2Features, avx2),
#endif
    LASERNET_GEMM_KERNEL(0, scalar),
};

#undef LASERNET_GEMM_KERNEL

const GemmKernel& active_gemm_kernel() {
  const CpuFeatures active = active_features();
  for (const GemmKernel& kernel : kGemmKernels)
    if ((active & kernel.features) == kernel.features) return kernel;
  return kGemmKernels[std::size(kGemmKernels) - 1];
}

}  // namespace

void sgemm(const GemmArgs& args, float* workspace, std::size_t workspace_floats, int num_threads) {
  validate_gemm_args(args);
  const std::size_t needed = sgemm_workspace_floats(args.m, args.n, args.k, num_threads);
  if (!check_run(args, workspace, workspace_floats, needed, num_threads)) return;
  active_gemm_kernel().gemm(args, workspace, num_threads);
}

void detail::sgemm_im2col(const GemmArgs& args, const Im2colSource& b, float* workspace, std::size_t workspace_floats,
                          int num_threads) {
  const Conv2dShape& s = b.shape;
  detail::require(!args.trans_b && args.k == s.patch_size() && args.n == s.out_h() * s.out_w(), "sgemm_im2col", [&] {
    return "k " + std::to_string(args.k) + " and n " + std::to_string(args.n) + " do not match the im2col matrix " +
           std::to_string(s.patch_size()) + " x " + std::to_string(s.out_h() * s.out_w());
  });
  // A dense B of the same size stands in for the im2col matrix, so the rest is checked as sgemm checks it.
  GemmArgs dense = args;
  dense.b = b.input, dense.ldb = args.n;
  validate_gemm_args(dense);
  const std::size_t needed = sgemm_workspace_floats(args.m, args.n, args.k, num_threads);
  if (!check_run(args, workspace, workspace_floats, needed, num_threads)) return;
  active_gemm_kernel().im2col_gemm(args, b, workspace, num_threads);
}

std::size_t detail::shifted_rows_workspace_floats(std::int64_t m, std::int64_t virtual_columns, std::int64_t k,
                                                  int num_threads) {
#if defined(__aarch64__)
  return std::max(detail::scalar::shifted_rows_workspace_floats(m, virtual_columns, k, num_threads),
                  detail::neon::shifted_rows_workspace_floats(m, virtual_columns, k, num_threads));
#else
  return std::max({detail::scalar::shifted_rows_workspace_floats(m, virtual_columns, k, num_threads),
                   detail::avx2::shifted_rows_workspace_floats(m, virtual_columns, k, num_threads),
                   detail::avx512::shifted_rows_workspace_floats(m, virtual_columns, k, num_threads)});
#endif
}

void detail::sgemm_shifted_rows(const GemmArgs& args, const ShiftedRowsSource& b, float* workspace,
                                std::size_t workspace_floats, int num_threads) {
  const std::int64_t window = b.kernel_h * b.kernel_w;
  detail::require(b.padded != nullptr && b.kernel_h >= 1 && b.kernel_w >= 1 && b.out_h() >= 1 && b.out_w() >= 1,
                  "sgemm_shifted_rows", [&] {
                    return "padded input " + std::to_string(b.padded_h) + "x" + std::to_string(b.padded_w) +
                           " for kernel " + std::to_string(b.kernel_h) + "x" + std::to_string(b.kernel_w);
                  });
  detail::require(!args.trans_b && args.k > 0 && args.k % window == 0 && args.n == b.out_h() * b.out_w(),
                  "sgemm_shifted_rows", [&] {
                    return "k " + std::to_string(args.k) + " and n " + std::to_string(args.n) + " do not match a " +
                           std::to_string(b.kernel_h) + "x" + std::to_string(b.kernel_w) + " window over " +
                           std::to_string(b.out_h() * b.out_w()) + " pixels";
                  });
  // A dense B of the same size stands in for the shifted rows, so the rest is checked as sgemm checks it.
  GemmArgs dense = args;
  dense.b = b.padded, dense.ldb = args.n;
  validate_gemm_args(dense);
  const std::size_t needed = shifted_rows_workspace_floats(args.m, b.virtual_columns(), args.k, num_threads);
  if (!check_run(args, workspace, workspace_floats, needed, num_threads)) return;
  active_gemm_kernel().shifted_rows_gemm(args, b, workspace, num_threads);
}

}  // namespace lasernet::kernels
