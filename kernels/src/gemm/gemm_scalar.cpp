// Portable C++ micro-kernel for the scalar level (x86-64 without AVX2+FMA, or an ISA limit);
// compiled for the architecture's baseline.

#include <cstdint>
#include <cstring>
#include <utility>

#include "cpu/parallel.h"
#include "gemm_isa.h"

namespace lasernet::kernels::detail::scalar {
namespace {

#include "gemm_common.inc"

constexpr int kMr = 4;
constexpr int kNr = 16;
constexpr Index kCopyLanes = kNr;
struct VectorMove {
  [[gnu::always_inline]] static void vector(const float* source, float* destination) {
    std::memcpy(destination, source, sizeof(float) * kCopyLanes);
  }
  [[gnu::always_inline]] static void zero(float* destination) {
    std::memset(destination, 0, sizeof(float) * kCopyLanes);
  }
};

template <int Rows, typename Copy, typename BRows>
void micro_kernel(Index kc, const float* ap, BRows b_rows, float* c, Index ldc, bool accumulate,
                  NextBlockWork<Copy>& work) {
  // Prefetching is left to the hardware on this path; the copies are plain moves before the FMAs.
  for (Index m = 0; m < work.copies; ++m) work.copy.template move_one<VectorMove>();
  float acc[Rows][kNr] = {};
  for (Index p = 0; p < kc; ++p) {
    const float* bp = b_rows.take();
    for (int r = 0; r < Rows; ++r) {
      for (int j = 0; j < kNr; ++j) acc[r][j] += ap[r] * bp[j];
    }
    ap += kMr;
  }
  for (int r = 0; r < Rows; ++r) {
    for (int j = 0; j < kNr; ++j) c[r * ldc + j] = accumulate ? c[r * ldc + j] + acc[r][j] : acc[r][j];
  }
}

#include "gemm_driver.inc"
#include "gemm_shifted_rows_driver.inc"
// One blocking for every shape: this fallback is for correctness on old CPUs, not tuned.
constexpr BlockingPlan kBlocking{{128, 2048, 256}, {128, 2048, 256}};
constexpr Blocking kShiftedRowsBlocking{128, 256, 256};

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::scalar
