#include <cstdint>
#include <xsimd/xsimd.hpp>

namespace lasernet::bench::avx512 {
namespace {
using Arch = xsimd::avx512f;
// 16 + 2 of the 32 zmm registers; covers latency up to 8 on two pipes.
constexpr int kChains = 16;
#include "peak_fma_loop.inc"
}  // namespace
std::int64_t peak_fma_flops(std::int64_t iterations) { return fma_loop(iterations); }
}  // namespace lasernet::bench::avx512
