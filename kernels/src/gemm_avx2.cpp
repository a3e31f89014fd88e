// Compiled with the AVX2 and FMA flags only; reached through gemm.cpp when the CPU has both.

#include <cstdint>
#include <cstring>
#include <utility>
#include <xsimd/xsimd.hpp>

#include "gemm_isa.h"
#include "parallel.h"

namespace lasernet::kernels::detail::avx2 {
namespace {

using Arch = xsimd::fma3<xsimd::avx2>;
// 6 x 16: 12 accumulators + 2 B vectors + 1 broadcast of the 16 ymm registers, enough
// independent FMA chains to cover two pipes of latency 4.
constexpr int kVecs = 2;
constexpr int kMr = 6;
constexpr int kNr = 16;
#include "gemm_common.inc"
#include "gemm_micro_kernel_xsimd.inc"
#include "gemm_driver.inc"
#include "gemm_shifted_rows_driver.inc"
// The deep one-row-block blocking of AVX-512 measured no better here, so both shapes block alike.
constexpr BlockingPlan kBlocking{{120, 768, 288}, {120, 768, 288}};
// nc 768 measured best of 96 to 768 for the shifted rows (docs/performance.md, AVX2 blocking).
constexpr Blocking kShiftedRowsBlocking{120, 768, 576};

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::avx2
