#include "peak_fma.h"

#include <omp.h>

#include <chrono>

namespace lasernet::bench {
namespace avx512 {
std::int64_t peak_fma_flops(std::int64_t iterations);
}
namespace avx2 {
std::int64_t peak_fma_flops(std::int64_t iterations);
}
namespace avx512_bf16 {
std::int64_t peak_bf16_dot_flops(std::int64_t iterations);
}
namespace avx512_vnni {
std::int64_t peak_vnni_dot_ops(std::int64_t iterations);
}

namespace {

// Runs `loop` on `threads` threads for about 50 ms: GFLOPS.
template <typename Loop>
double gflops_over_50_ms(int threads, Loop&& loop) {
  constexpr std::int64_t kIterations = 1 << 18;
  const auto start = std::chrono::steady_clock::now();
  double flops = 0.0, seconds = 0.0;
  while (seconds < 0.05) {
    std::int64_t done = 0;
#pragma omp parallel num_threads(threads) reduction(+ : done)
    done += loop(kIterations);
    flops += static_cast<double>(done);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return flops / seconds * 1e-9;
}

}  // namespace

std::int64_t peak_fma_flops(std::int64_t iterations) { return peak_fma_flops(iterations, kernels::detected_isa()); }

std::int64_t peak_fma_flops(std::int64_t iterations, kernels::Isa isa) {
  using kernels::Isa;
  switch (isa) {
    case Isa::kAvx512:
      return avx512::peak_fma_flops(iterations);
    case Isa::kAvx2:
      return avx2::peak_fma_flops(iterations);
    default:
      break;  // scalar; the benchmarks are built for x86-64 only
  }
  volatile float acc = 1.0f;
  for (std::int64_t i = 0; i < iterations; ++i) acc = acc * 0.999999f + 1e-7f;
  return iterations * 2;
}

double peak_gflops_now(int threads, kernels::Isa isa) {
  return gflops_over_50_ms(threads, [isa](std::int64_t iterations) { return peak_fma_flops(iterations, isa); });
}

std::int64_t peak_bf16_dot_flops(std::int64_t iterations) {
  if ((kernels::active_features() & kernels::kFeatureAvx512Bf16) == 0) return 0;
  return avx512_bf16::peak_bf16_dot_flops(iterations);
}

double peak_bf16_gflops_now(int threads) {
  if ((kernels::active_features() & kernels::kFeatureAvx512Bf16) == 0) return 0.0;
  return gflops_over_50_ms(threads, avx512_bf16::peak_bf16_dot_flops);
}

std::int64_t peak_vnni_dot_ops(std::int64_t iterations) {
  if ((kernels::active_features() & kernels::kFeatureAvx512Vnni) == 0) return 0;
  return avx512_vnni::peak_vnni_dot_ops(iterations);
}

double peak_vnni_gops_now(int threads) {
  if ((kernels::active_features() & kernels::kFeatureAvx512Vnni) == 0) return 0.0;
  return gflops_over_50_ms(threads, avx512_vnni::peak_vnni_dot_ops);
}

}  // namespace lasernet::bench
