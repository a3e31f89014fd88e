#pragma once

#include <cstdint>

namespace lasernet::bench {

// C = A * B with Eigen (row-major maps, no copies), on `threads` OpenMP threads. Compiled with the
// AVX-512 flags so the peer uses its widest kernels on this machine; the caller must check the CPU.
void eigen_gemm(const float* a, const float* b, float* c, std::int64_t m, std::int64_t n, std::int64_t k, int threads);

// Which SIMD instruction sets Eigen was compiled to use.
const char* eigen_simd_name();

}  // namespace lasernet::bench
