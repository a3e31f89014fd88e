#include <cstdint>
#include <xsimd/xsimd.hpp>

namespace lasernet::bench::avx2 {
namespace {
using Arch = xsimd::fma3<xsimd::avx2>;
// 12 + 2 of the 16 ymm registers; covers latency 4 (Zen, Skylake) and up to 6 on two pipes.
constexpr int kChains = 12;
#include "peak_fma_loop.inc"
}  // namespace
std::int64_t peak_fma_flops(std::int64_t iterations) { return fma_loop(iterations); }
}  // namespace lasernet::bench::avx2
