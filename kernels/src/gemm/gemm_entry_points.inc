// The functions every per-ISA GEMM translation unit exports to gemm.cpp (declared in
// gemm_isa.h). Included in that ISA's namespace, after its anonymous namespace defines kBlocking
// and kShiftedRowsBlocking.

std::size_t gemm_workspace_floats(std::int64_t m, std::int64_t n, std::int64_t k, int threads) {
  return workspace_floats(kBlocking, m, n, k, threads);
}

void gemm(const GemmArgs& args, float* workspace, int threads) {
  run_gemm(args, DenseB{args}, kBlocking, workspace, threads);
}

void im2col_gemm(const GemmArgs& args, const Im2colSource& b, float* workspace, int threads) {
  run_gemm(args, Im2colB{b}, kBlocking, workspace, threads);
}

std::size_t shifted_rows_workspace_floats(std::int64_t m, std::int64_t virtual_columns, std::int64_t k, int threads) {
  return shifted_rows_workspace(kShiftedRowsBlocking, m, virtual_columns, k, threads);
}

static_assert(kShiftedRowsBlocking.kc <= kShiftedRowsMaxKc, "the tap table holds one k block");

void shifted_rows_gemm(const GemmArgs& args, const ShiftedRowsSource& b, float* workspace, int threads) {
  run_shifted_rows_gemm(args, b, kShiftedRowsBlocking, workspace, threads);
}
