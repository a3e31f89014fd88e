// LaserNet's most common layer: a 64 -> 64 channel 3x3 convolution, padding 1, on a 64 x 512 image,
// with its fused bias + residual + ReLU epilogue: Conv3x3 as the engine runs it (the first usable
// entry of conv_implementations(), NHWC batch-reduce GEMM where AVX2 or AVX-512 runs), Conv3x3Gemm
// as the NCHW fallback runs it (SGEMM packing its B panels straight from the image).
#include <benchmark/benchmark.h>

#include <string>

#include "bench_support.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_implementations.h"

namespace {

using lasernet::kernels::AlignedBuffer;

using lasernet::bench::random_buffer;

void conv3x3(benchmark::State& state, int channels, int height, int width, int threads) {
  lasernet::kernels::ConvLayer layer;
  auto& w = layer.window;
  w.in_channels = w.out_channels = channels, w.in_h = height, w.in_w = width;
  w.kernel_h = w.kernel_w = 3, w.pad_h = w.pad_w = 1;
  const auto& impl = lasernet::kernels::choose_conv_implementation(layer);
  const std::size_t pixels = static_cast<std::size_t>(height) * width;
  AlignedBuffer x = random_buffer(channels * pixels, 1), weight = random_buffer(layer.weight_floats(), 2);
  AlignedBuffer bias = random_buffer(channels, 3), residual = random_buffer(channels * pixels, 4), y(channels * pixels);
  AlignedBuffer packed(impl.packed_floats(layer)), ws(impl.workspace_floats(layer, threads));
  impl.pack(layer, weight.data(), bias.data(), packed.data());
  lasernet::kernels::ConvTensors t;
  t.input = x.data(), t.input_stride = channels;
  t.residual = residual.data(), t.residual_stride = channels;
  t.relu = true;
  t.output = y.data(), t.output_stride = channels;
  const double flops = 2.0 * channels * channels * 9 * static_cast<double>(pixels);
  lasernet::bench::run_and_report_flops(state, flops, threads, lasernet::kernels::active_isa(), impl.name, [&] {
    impl.run(layer, packed.data(), t, ws.data(), ws.size(), threads);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  });
}

void conv3x3_gemm(benchmark::State& state, int channels, int height, int width, int threads) {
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
    benchmark::RegisterBenchmark(("Conv3x3Gemm/64/64x512/threads:" + std::to_string(t)).c_str(), conv3x3_gemm, 64, 64,
                                 512, t)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
