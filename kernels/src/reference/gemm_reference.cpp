#include "lasernet/kernels/reference.h"

namespace lasernet::kernels::reference {

void sgemm(const GemmArgs& g) {
  validate_gemm_args(g);
  for (std::int64_t i = 0; i < g.m; ++i) {
    for (std::int64_t j = 0; j < g.n; ++j) {
      double sum = 0.0;
      for (std::int64_t p = 0; p < g.k; ++p) {
        const float a = g.trans_a ? g.a[p * g.lda + i] : g.a[i * g.lda + p];
        const float b = g.trans_b ? g.b[j * g.ldb + p] : g.b[p * g.ldb + j];
        sum += static_cast<double>(a) * static_cast<double>(b);
      }
      if (g.epilogue.bias != nullptr) sum += g.epilogue.bias[i];
      if (g.epilogue.residual != nullptr) sum += g.epilogue.residual[i * g.epilogue.ldr + j];
      if (g.epilogue.relu && sum < 0.0) sum = 0.0;
      g.c[i * g.ldc + j] = static_cast<float>(sum);
    }
  }
}

}  // namespace lasernet::kernels::reference
