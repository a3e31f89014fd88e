// LaserNet's most common layer: a 64 -> 64 channel 3x3 convolution, padding 1, on a 64 x 512 image,
// with its fused bias + residual + ReLU epilogue, as conv2d runs it (SGEMM packing its B panels
// straight from the image).
#include <benchmark/benchmark.h>

#include <string>

#include "bench_support.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv2d.h"

namespace {

using lasernet::kernels::AlignedBuffer;

using lasernet::bench::random_buffer;

void conv3x3(benchmark::State& state, int channels, int height, int width, int threads) {
  lasernet::kernels::Conv2dShape s;
  s.in_channels = s.out_channels = channels, s.in_h = height, s.in_w = width;
  s.kernel_h = s.kernel_w = 3, s.pad_h = s.pad_w = 1;
  const std::size_t pixels = static_cast<std::size_t>(height) * width;
  AlignedBuffer x = random_buffer(channels * pixels, 1), w = random_buffer(channels * s.patch_size(), 2);
  AlignedBuffer bias = random_buffer(channels, 3), residual = random_buffer(channels * pixels, 4), y(channels * pixels);
  AlignedBuffer ws(lasernet::kernels::conv2d_workspace_floats(s, threads));
  lasernet::kernels::ConvEpilogue e;
  e.bias = bias.data();
  e.residual = residual.data();
  e.relu = true;
  const double flops = 2.0 * channels * s.patch_size() * static_cast<double>(pixels);
  const lasernet::kernels::Isa isa = lasernet::kernels::active_isa();
  lasernet::bench::run_and_report_flops(state, flops, threads, isa, lasernet::kernels::isa_name(isa), [&] {
    lasernet::kernels::conv2d(s, x.data(), w.data(), e, {y.data()}, ws.data(), ws.size(), threads);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  });
}

const bool kRegistered = [] {
  for (int t : {1, 2}) {
    benchmark::RegisterBenchmark(("Conv3x3/64/64x512/threads:" + std::to_string(t)).c_str(), conv3x3, 64, 64, 512, t)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
