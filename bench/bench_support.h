#pragma once

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstddef>
#include <random>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/isa.h"
#include "peak_fma.h"

namespace lasernet::bench {

// Uniform values in [-1, 1): inputs whose products neither overflow nor are all zero.
inline kernels::AlignedBuffer random_buffer(std::size_t n, unsigned seed) {
  kernels::AlignedBuffer buf(n);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) buf[i] = dist(rng);
  return buf;
}

// Runs the benchmark loop and reports GFLOPS and `of_peak`: that rate over the FMA peak of `isa`
// on the same threads, measured straight after the loop.
template <typename Body>
void run_and_report_flops(benchmark::State& state, double flops_per_iteration, int threads, kernels::Isa isa,
                          const char* label, Body body) {
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) body();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double flops = flops_per_iteration * static_cast<double>(state.iterations());
  state.counters["GFLOPS"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
  // Always set, even as 0: the CSV reporter aborts when runs' counters differ.
  state.counters["of_peak"] = seconds > 0.0 ? flops / seconds * 1e-9 / peak_gflops_now(threads, isa) : 0.0;
  state.SetLabel(label);
}

}  // namespace lasernet::bench
