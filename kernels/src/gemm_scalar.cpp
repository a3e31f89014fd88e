// Portable C++ micro-kernel for CPUs without AVX2+FMA; compiled for the x86-64 baseline.

#include <cstdint>
#include <cstring>
#include <utility>

#include "gemm_isa.h"
#include "parallel.h"

namespace lasernet::kernels::detail::scalar {
namespace {

#include "gemm_common.inc"

constexpr int kMr = 4;
constexpr int kNr = 16;

template <int Rows>
void micro_kernel(Index kc, const float* ap, const float* bp, float* c, Index ldc, bool accumulate,
                  const LinePrefetch& /*prefetch: left to the hardware on this path*/) {
  float acc[Rows][kNr] = {};
  for (Index p = 0; p < kc; ++p) {
    for (int r = 0; r < Rows; ++r) {
      for (int j = 0; j < kNr; ++j) acc[r][j] += ap[r] * bp[j];
    }
    ap += kMr;
    bp += kNr;
  }
  for (int r = 0; r < Rows; ++r) {
    for (int j = 0; j < kNr; ++j) c[r * ldc + j] = accumulate ? c[r * ldc + j] + acc[r][j] : acc[r][j];
  }
}

#include "gemm_driver.inc"
constexpr Blocking kBlocking{128, 2048, 256};

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::scalar
