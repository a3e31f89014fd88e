// The measurement behind the Winograd cost model (kMinChannels in
// kernels/src/winograd/winograd_f32_xsimd.cpp): this engine's Winograd F(4x4, 3x3) against its own
// direct kernel, both of the same ISA, on 3x3 stride-1 layers of C -> C channels at LaserNet's
// resolutions with its second convolution's epilogue (bias, residual, ReLU), timed in alternating
// rounds in one process. Prints a Markdown table per ISA and, per ISA and thread count, the fewest
// channels from which Winograd was faster at every wider count measured.
//
//   lasernet_winograd_crossover [--channels 16,24,32,40,48,64,96,128] [--threads 1,2] [--seconds 1]
//                               [--isas avx512,avx2]
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/isa.h"
#include "timing_and_lists.h"

namespace {

using lasernet::kernels::AlignedBuffer;
using lasernet::kernels::ConvAlgorithm;
using lasernet::kernels::ConvImplementation;
using lasernet::kernels::ConvLayer;

struct Options {
  std::vector<int> channels = {16, 24, 32, 40, 48, 64, 96, 128};
  std::vector<int> threads = {1, 2};
  double seconds = 1.0;  // per layer, per algorithm, split over the rounds
  std::vector<std::string> isas = {"avx512", "avx2"};
};

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) out.push_back(item);
  return out;
}

Options parse(int argc, char** argv) {
  Options o;
  if (argc % 2 == 0) throw std::invalid_argument(std::string("'") + argv[argc - 1] + "' needs a value");
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string name = argv[i], value = argv[i + 1];
    if (name == "--channels") {
      o.channels = lasernet::bench::parse_positive_list(name, value);
    } else if (name == "--threads") {
      o.threads = lasernet::bench::parse_positive_list(name, value);
    } else if (name == "--seconds") {
      o.seconds = std::stod(value);
    } else if (name == "--isas") {
      o.isas = split(value);
    } else {
      throw std::invalid_argument("unknown argument '" + name + "'");
    }
  }
  std::sort(o.channels.begin(), o.channels.end());
  return o;
}

// LaserNet's resolution for a width of C channels: its 64-channel blocks run at 64 x 512, its
// 128-channel ones at 64 x 256 (the small model: 24 and 48 likewise).
ConvLayer layer_of(int channels) {
  ConvLayer layer;
  auto& w = layer.window;
  w.in_channels = w.out_channels = channels;
  w.in_h = 64;
  w.in_w = channels <= 64 ? 512 : 256;
  w.kernel_h = w.kernel_w = 3;
  w.pad_h = w.pad_w = 1;
  return layer;
}

AlignedBuffer random_buffer(std::size_t n, unsigned seed) {
  AlignedBuffer b(n);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) b.data()[i] = u(rng);
  return b;
}

struct Runner {
  const ConvImplementation& impl;
  ConvLayer layer;
  AlignedBuffer packed, input, residual, output, workspace;
  lasernet::kernels::ConvTensors t;

  Runner(const ConvLayer& l, ConvAlgorithm algorithm, int threads)
      : impl((lasernet::kernels::set_conv_algorithm(algorithm), lasernet::kernels::choose_conv_implementation(l))),
        layer(l) {
    lasernet::kernels::set_conv_algorithm(ConvAlgorithm::kAuto);
    const auto& w = layer.window;
    const std::size_t pixels = static_cast<std::size_t>(w.in_h * w.in_w);
    const AlignedBuffer weight = random_buffer(layer.weight_floats(), 1);
    const AlignedBuffer bias = random_buffer(static_cast<std::size_t>(w.out_channels), 2);
    packed = AlignedBuffer(impl.packed_floats(layer));
    impl.pack(layer, weight.data(), bias.data(), packed.data());
    input = random_buffer(pixels * w.in_channels, 3);
    residual = random_buffer(pixels * w.out_channels, 4);
    output = AlignedBuffer(pixels * w.out_channels);
    workspace = AlignedBuffer(impl.workspace_floats(layer, threads));
    t.input = input.data(), t.input_stride = w.in_channels;
    t.residual = residual.data(), t.residual_stride = w.out_channels;
    t.relu = true;
    t.output = output.data(), t.output_stride = w.out_channels;
  }
  void run(int threads) { impl.run(layer, packed.data(), t, workspace.data(), workspace.size(), threads); }
};

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    for (const std::string& isa_text : o.isas) {
      const lasernet::kernels::Isa isa = lasernet::kernels::parse_isa(isa_text);
      const auto supported = lasernet::kernels::supported_isas();
      if (std::find(supported.begin(), supported.end(), isa) == supported.end()) {
        std::printf("\n%s: not on this CPU, skipped\n", isa_text.c_str());
        continue;
      }
      lasernet::kernels::set_isa_limit(isa);
      std::map<int, std::vector<double>> speedups;  // threads -> Winograd speed-up per channel count
      for (int threads : o.threads) {
        omp_set_num_threads(threads);
        std::printf(
            "\n%s, %d thread(s)\n\n| layer | direct | ms | Winograd | ms | Winograd speed-up |\n"
            "| --- | --- | --- | --- | --- | --- |\n",
            isa_text.c_str(), threads);
        for (int channels : o.channels) {
          const ConvLayer layer = layer_of(channels);
          Runner direct(layer, ConvAlgorithm::kDirect, threads), winograd(layer, ConvAlgorithm::kWinograd, threads);
          constexpr int kRounds = 4;
          std::vector<double> a, b;
          for (int r = 0; r < kRounds; ++r) {
            a.push_back(lasernet::bench::time_calls([&] { direct.run(threads); }, o.seconds / kRounds));
            b.push_back(lasernet::bench::time_calls([&] { winograd.run(threads); }, o.seconds / kRounds));
          }
          std::sort(a.begin(), a.end());
          std::sort(b.begin(), b.end());
          const double ta = (a[1] + a[2]) / 2, tb = (b[1] + b[2]) / 2;
          speedups[threads].push_back(ta / tb);
          std::printf("| %d->%d %lldx%lld +res relu | %s | %.3f | %s | %.3f | %.2fx |\n", channels, channels,
                      static_cast<long long>(layer.window.in_h), static_cast<long long>(layer.window.in_w),
                      direct.impl.name, ta * 1e3, winograd.impl.name, tb * 1e3, ta / tb);
        }
      }
      std::printf("\n%s crossover (the fewest channels from which Winograd was faster at every wider count):\n",
                  isa_text.c_str());
      for (const auto& [threads, s] : speedups) {
        int from = -1;
        for (std::size_t i = s.size(); i-- > 0;) {
          if (s[i] <= 1.0) break;
          from = o.channels[i];
        }
        std::printf("  %d thread(s): %s\n", threads, from < 0 ? "none" : std::to_string(from).c_str());
      }
    }
    lasernet::kernels::set_isa_limit(lasernet::kernels::detected_isa());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "winograd_crossover: %s\n", e.what());
    return 1;
  }
  return 0;
}
