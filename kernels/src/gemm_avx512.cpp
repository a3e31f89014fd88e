// Compiled with the AVX-512 flags only; reached through gemm.cpp when the CPU has AVX-512.

#include <cstdint>
#include <cstring>
#include <utility>
#include <xsimd/xsimd.hpp>

#include "gemm_isa.h"
#include "parallel.h"

namespace lasernet::kernels::detail::avx512 {
namespace {

using Arch = xsimd::avx512f;
// 8 x 48: 24 accumulators + 3 B vectors + 1 broadcast of the 32 zmm registers; 8 rows divide
// LaserNet's 64 and 128 channels, so no M edge tiles on its convolutions.
constexpr int kVecs = 3;
constexpr int kMr = 8;
constexpr int kNr = 48;
#include "gemm_common.inc"
#include "gemm_micro_kernel_xsimd.inc"
#include "gemm_driver.inc"
#include "gemm_shifted_rows_driver.inc"
constexpr BlockingPlan kBlocking{{128, 768, 192}, {128, 96, 576}};
constexpr Blocking kShiftedRowsBlocking{128, 192, 576};

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::avx512
