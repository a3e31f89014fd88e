#include "peak_fma.h"

#include <omp.h>

#include <chrono>

namespace lasernet::bench {
namespace avx512 { std::int64_t peak_fma_flops(std::int64_t iterations); }
namespace avx2 { std::int64_t peak_fma_flops(std::int64_t iterations); }

std::int64_t peak_fma_flops(std::int64_t iterations) { return peak_fma_flops(iterations, kernels::detected_isa()); }

std::int64_t peak_fma_flops(std::int64_t iterations, kernels::Isa isa) {
  using kernels::Isa;
  switch (isa) {
    case Isa::kAvx512: return avx512::peak_fma_flops(iterations);
    case Isa::kAvx2: return avx2::peak_fma_flops(iterations);
    case Isa::kScalar: break;
  }
  volatile float acc = 1.0f;
  for (std::int64_t i = 0; i < iterations; ++i) acc = acc * 0.999999f + 1e-7f;
  return iterations * 2;
}

double peak_gflops_now(int threads, kernels::Isa isa) {
  constexpr std::int64_t kIterations = 1 << 18;
  const auto start = std::chrono::steady_clock::now();
  double flops = 0.0, seconds = 0.0;
  while (seconds < 0.05) {
    std::int64_t done = 0;
#pragma omp parallel num_threads(threads) reduction(+ : done)
    done += peak_fma_flops(kIterations, isa);
    flops += static_cast<double>(done);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return flops / seconds * 1e-9;
}

}  // namespace lasernet::bench
