// The functions every per-ISA GEMM translation unit exports to gemm.cpp (declared in
// gemm_isa.h). Included in that ISA's namespace, after its anonymous namespace defines kBlocking.

std::size_t gemm_workspace_floats(std::int64_t m, std::int64_t n, std::int64_t k, int threads) {
  return workspace_floats(kBlocking, m, n, k, threads);
}

void gemm(const GemmArgs& args, float* workspace, int threads) {
  run_gemm(args, DenseB{args}, kBlocking, workspace, threads);
}

void im2col_gemm(const GemmArgs& args, const Im2colSource& b, float* workspace, int threads) {
  run_gemm(args, Im2colB{b}, kBlocking, workspace, threads);
}
