// The vdpbf16ps peak: compiled with the AVX512-BF16 flags, called only where the CPU has them.
#include <immintrin.h>

#include <cstdint>

namespace lasernet::bench::avx512_bf16 {

// 16 independent accumulators and two constant operands, in registers, as the FMA loop: covers a
// latency up to 8 on two pipes. Each vdpbf16ps does 16 lanes x 2 products, 64 operations.
std::int64_t peak_bf16_dot_flops(std::int64_t iterations) {
  constexpr int kChains = 16;
  __m512 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm512_set1_ps(1.0f + 0.001f * static_cast<float>(i));
  const __m512bh a = (__m512bh)_mm512_set1_epi32(0x3f7f3f7f), b = (__m512bh)_mm512_set1_epi32(0x33d633d6);
  for (std::int64_t it = 0; it < iterations; ++it) {
#pragma GCC unroll 16
    for (int i = 0; i < kChains; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], a, b);
  }
  __m512 sum = _mm512_setzero_ps();
  for (int i = 0; i < kChains; ++i) sum = _mm512_add_ps(sum, acc[i]);
  volatile float sink = _mm512_reduce_add_ps(sum);
  (void)sink;
  return iterations * kChains * 16 * 4;
}

}  // namespace lasernet::bench::avx512_bf16
