#include "eigen_gemm.h"

#include <Eigen/Core>

namespace lasernet::bench {

void eigen_gemm(const float* a, const float* b, float* c, std::int64_t m, std::int64_t n, std::int64_t k, int threads) {
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::setNbThreads(threads);
  Eigen::Map<const RowMajor> ma(a, m, k), mb(b, k, n);
  Eigen::Map<RowMajor> mc(c, m, n);
  mc.noalias() = ma * mb;
}

const char* eigen_simd_name() { return Eigen::SimdInstructionSetsInUse(); }

}  // namespace lasernet::bench
