#pragma once

#include <benchmark/benchmark.h>

#include <chrono>

#include "lasernet/kernels/isa.h"
#include "peak_fma.h"
#include "random_buffer.h"

namespace lasernet::bench {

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
