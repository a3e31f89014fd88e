// The xsimd GEMM of one ISA. CMake compiles this file once per ISA (kernels/CMakeLists.txt), with
// that ISA's flags and LASERNET_GEMM_ISA naming its namespace; gemm.cpp dispatches among them.
// Nothing else is built with ISA flags, so the library runs on any x86-64 (or AArch64) CPU.

#include <cstdint>
#include <cstring>
#include <utility>
#include <xsimd/xsimd.hpp>

#include "cpu/parallel.h"
#include "gemm_isa.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA {
namespace {

#if defined(LASERNET_GEMM_AVX512)
using Arch = xsimd::avx512f;
// 8 x 48: 24 accumulators + 3 B vectors + 1 broadcast of the 32 zmm registers; 8 rows divide
// LaserNet's 64 and 128 channels, so no M edge tiles on its convolutions.
constexpr int kVecs = 3;
constexpr int kMr = 8;
constexpr int kNr = 48;
#elif defined(LASERNET_GEMM_AVX2)
using Arch = xsimd::fma3<xsimd::avx2>;
// 6 x 16: 12 accumulators + 2 B vectors + 1 broadcast of the 16 ymm registers, enough
// independent FMA chains to cover two pipes of latency 4.
constexpr int kVecs = 2;
constexpr int kMr = 6;
constexpr int kNr = 16;
#elif defined(LASERNET_GEMM_NEON)
using Arch = xsimd::neon64;
// 8 x 8: 16 accumulators + 2 B vectors + 8 A values of the 32 NEON registers. FMLA has no memory
// operand, so each row's A takes a register; 8 rows divide LaserNet's channel counts, and 16
// independent FMA chains cover four pipes of latency 4 (Neoverse V1) and two (N2, Cortex-A78).
constexpr int kVecs = 2;
constexpr int kMr = 8;
constexpr int kNr = 8;
#else
#error "define LASERNET_GEMM_AVX512, LASERNET_GEMM_AVX2 or LASERNET_GEMM_NEON"
#endif

// The parts of one ISA's GEMM, each using what the ones before it define: the order is not
// alphabetical, so clang-format must not sort it.
// clang-format off
#include "gemm_common.inc"
#include "gemm_micro_kernel_xsimd.inc"
#include "gemm_driver.inc"
#include "gemm_shifted_rows_driver.inc"
// clang-format on

#if defined(LASERNET_GEMM_AVX512)
constexpr BlockingPlan kBlocking{{128, 768, 192}, {128, 96, 576}};
constexpr Blocking kShiftedRowsBlocking{128, 192, 576};
#else
// The deep one-row-block blocking of AVX-512 measured no better here, so both shapes block alike.
// NEON takes AVX2's: no ARM core was here to tune on.
constexpr BlockingPlan kBlocking{{120, 768, 288}, {120, 768, 288}};
// nc 768 measured best of 96 to 768 for the shifted rows (docs/performance.md, "Figures behind choices in the code").
constexpr Blocking kShiftedRowsBlocking{120, 768, 576};
#endif

}  // namespace

#include "gemm_entry_points.inc"

}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA
