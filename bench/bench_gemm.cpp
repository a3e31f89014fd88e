// SGEMM, Eigen's GEMM on the same shapes, and the machine's FMA peak, side by side in one run.
// Every benchmark reports GFLOPS; multi-threaded ones use real time, since their CPU time is summed.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "bench_support.h"
#include "eigen_gemm.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/gemm.h"
#include "lasernet/kernels/isa.h"
#include "peak_fma.h"

namespace {

using lasernet::kernels::AlignedBuffer;

struct Shape {
  std::int64_t m, n, k;
};

// LaserNet's 3x3 convolutions at 64 x 512 as GEMMs (M = out channels, K = 9 x in channels,
// N = pixels: 64 x 512 at full width, 64 x 128 after two stride-(1,2) stages), and square 1024.
const std::vector<Shape> kShapes = {{64, 32768, 576}, {64, 16384, 576}, {128, 8192, 1152}, {1024, 1024, 1024}};
const std::vector<int> kThreads = {1, 2};

using lasernet::bench::random_buffer;

// Its of_peak is the loop's rate over the same loop measured straight after: a check of the
// drift within one benchmark, which the other benchmarks' of_peak also carries.
void peak_fma(benchmark::State& state, int threads) {
  constexpr std::int64_t kIterations = 1 << 22;
  std::int64_t flops = 0;
  const auto run = [&] {
    std::int64_t done = 0;
#pragma omp parallel num_threads(threads) reduction(+ : done)
    done += lasernet::bench::peak_fma_flops(kIterations);
    flops = done;
  };
  run();
  const lasernet::kernels::Isa isa = lasernet::kernels::detected_isa();
  lasernet::bench::run_and_report_flops(state, static_cast<double>(flops), threads, isa,
                                        lasernet::kernels::isa_name(isa), run);
}

// A dot-product instruction's peak: vdpbf16ps, what a bf16 convolution's GFLOPS are measured
// against, or vpdpbusd, what an int8 convolution's GOP/s are. `ops` runs register-only rounds
// (0 where the feature is not active), `peak_now` measures the same for 50 ms.
void peak_dot(benchmark::State& state, int threads, std::int64_t (*ops)(std::int64_t), double (*peak_now)(int),
              const char* feature, const char* counter) {
  if (ops(1) == 0) {
    state.SkipWithError((std::string("this CPU lacks ") + feature + " (or it is withheld)").c_str());
    return;
  }
  constexpr std::int64_t kIterations = 1 << 22;
  std::int64_t done_all = 0;
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    std::int64_t done = 0;
#pragma omp parallel num_threads(threads) reduction(+ : done)
    done += ops(kIterations);
    done_all += done;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  state.counters[counter] = benchmark::Counter(static_cast<double>(done_all) * 1e-9, benchmark::Counter::kIsRate);
  state.counters["of_peak"] = static_cast<double>(done_all) / seconds * 1e-9 / peak_now(threads);
  state.SetLabel(feature);
}

void peak_bf16_dot(benchmark::State& state, int threads) {
  peak_dot(state, threads, lasernet::bench::peak_bf16_dot_flops, lasernet::bench::peak_bf16_gflops_now, "avx512_bf16",
           "GFLOPS");
}

void peak_vnni_dot(benchmark::State& state, int threads) {
  peak_dot(state, threads, lasernet::bench::peak_vnni_dot_ops, lasernet::bench::peak_vnni_gops_now, "avx512_vnni",
           "GOPS");
}

void sgemm(benchmark::State& state, Shape s, int threads) {
  AlignedBuffer a = random_buffer(s.m * s.k, 1), b = random_buffer(s.k * s.n, 2), c(s.m * s.n);
  AlignedBuffer ws(lasernet::kernels::sgemm_workspace_floats(s.m, s.n, s.k, threads));
  lasernet::kernels::GemmArgs g;
  g.m = s.m, g.n = s.n, g.k = s.k;
  g.a = a.data(), g.lda = s.k, g.b = b.data(), g.ldb = s.n, g.c = c.data(), g.ldc = s.n;
  const lasernet::kernels::Isa isa = lasernet::kernels::active_isa();
  lasernet::bench::run_and_report_flops(state, 2.0 * s.m * s.n * s.k, threads, isa, lasernet::kernels::isa_name(isa),
                                        [&] {
                                          lasernet::kernels::sgemm(g, ws.data(), ws.size(), threads);
                                          benchmark::DoNotOptimize(c.data());
                                          benchmark::ClobberMemory();
                                        });
}

void eigen_sgemm(benchmark::State& state, Shape s, int threads) {
  if (lasernet::kernels::detected_isa() != lasernet::kernels::Isa::kAvx512) {
    state.SkipWithError("EigenSgemm is compiled for AVX-512, which this CPU lacks");
    return;
  }
  AlignedBuffer a = random_buffer(s.m * s.k, 1), b = random_buffer(s.k * s.n, 2), c(s.m * s.n);
  lasernet::bench::run_and_report_flops(
      state, 2.0 * s.m * s.n * s.k, threads, lasernet::kernels::Isa::kAvx512, lasernet::bench::eigen_simd_name(), [&] {
        lasernet::bench::eigen_gemm(a.data(), b.data(), c.data(), s.m, s.n, s.k, threads);
        benchmark::DoNotOptimize(c.data());
        benchmark::ClobberMemory();
      });
}

std::string shape_name(const char* prefix, Shape s, int threads) {
  return std::string(prefix) + "/" + std::to_string(s.m) + "/" + std::to_string(s.n) + "/" + std::to_string(s.k) +
         "/threads:" + std::to_string(threads);
}

const bool kRegistered = [] {
  for (int t : kThreads) {
    benchmark::RegisterBenchmark(("PeakFma/threads:" + std::to_string(t)).c_str(), peak_fma, t)->UseRealTime();
    benchmark::RegisterBenchmark(("PeakBf16Dot/threads:" + std::to_string(t)).c_str(), peak_bf16_dot, t)->UseRealTime();
    benchmark::RegisterBenchmark(("PeakVnniDot/threads:" + std::to_string(t)).c_str(), peak_vnni_dot, t)->UseRealTime();
  }
  for (const Shape& s : kShapes) {
    for (int t : kThreads) {
      benchmark::RegisterBenchmark(shape_name("Sgemm", s, t).c_str(), sgemm, s, t)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(shape_name("EigenSgemm", s, t).c_str(), eigen_sgemm, s, t)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
    }
  }
  return true;
}();

}  // namespace
