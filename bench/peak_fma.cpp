#include "peak_fma.h"

#include "lasernet/kernels/isa.h"

namespace lasernet::bench {
namespace avx512 { std::int64_t peak_fma_flops(std::int64_t iterations); }
namespace avx2 { std::int64_t peak_fma_flops(std::int64_t iterations); }

std::int64_t peak_fma_flops(std::int64_t iterations) {
  using kernels::Isa;
  switch (kernels::detected_isa()) {
    case Isa::kAvx512: return avx512::peak_fma_flops(iterations);
    case Isa::kAvx2: return avx2::peak_fma_flops(iterations);
    case Isa::kScalar: break;
  }
  volatile float acc = 1.0f;
  for (std::int64_t i = 0; i < iterations; ++i) acc = acc * 0.999999f + 1e-7f;
  return iterations * 2;
}

}  // namespace lasernet::bench
