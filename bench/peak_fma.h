#pragma once

#include <cstdint>

#include "lasernet/kernels/isa.h"

namespace lasernet::bench {

// Runs `iterations` rounds of register-only FMAs with the widest vectors the CPU has and returns the
// number of floating-point operations done (2 per lane per FMA), for a peak-throughput reference.
std::int64_t peak_fma_flops(std::int64_t iterations);
// The same with the vectors of `isa`.
std::int64_t peak_fma_flops(std::int64_t iterations, kernels::Isa isa);

// The FMA peak of `threads` threads with the vectors of `isa`, in GFLOPS, measured now over about
// 50 ms. A benchmark divides its own rate by it to report its share of the peak the machine gave
// in the same minute: on this shared VM the peak itself drifts by up to 10% within minutes.
double peak_gflops_now(int threads, kernels::Isa isa);

// Runs `iterations` rounds of register-only vdpbf16ps and returns the operations done (4 per lane:
// two products and two additions); 0, running nothing, where avx512_bf16 is not active.
std::int64_t peak_bf16_dot_flops(std::int64_t iterations);

// The vdpbf16ps peak of `threads` threads (2 multiply-adds per lane and instruction), in GFLOPS,
// measured the same way; 0 where avx512_bf16 is not active.
double peak_bf16_gflops_now(int threads);

// Runs `iterations` rounds of register-only vpdpbusd and returns the operations done (8 per lane:
// four products and four additions); 0, running nothing, where avx512_vnni is not active.
std::int64_t peak_vnni_dot_ops(std::int64_t iterations);

// The vpdpbusd peak of `threads` threads, in GOP/s, measured the same way; 0 where avx512_vnni
// is not active.
double peak_vnni_gops_now(int threads);

}  // namespace lasernet::bench
