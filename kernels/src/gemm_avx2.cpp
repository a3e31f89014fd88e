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
// The deep one-row-block blocking of AVX-512 measured no better here (forced with LASERNET_ISA=avx2
// on the AVX-512 machine, within its run-to-run spread), so both shapes block alike.
constexpr BlockingPlan kBlocking{{120, 768, 288}, {120, 768, 288}};
// In one A/B process pairing (tools/scripts/ab-conv2d.sh), against nc 192: nc 768 1.07x on a
// 128-channel layer at 64 x 128, 1.01x at 64 channels; nc 96 0.92x and kc 288 0.95-0.99x.
constexpr Blocking kShiftedRowsBlocking{120, 768, 576};

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::avx2
