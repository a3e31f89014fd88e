// Every distinct convolution of a LaserNet configuration, as the engine runs it (its chosen
// implementation, weights packed once, fused epilogue), against oneDNN's convolution primitive on
// the same shape, epilogue and threads, timed in alternating rounds in one process, beside the FMA
// peak measured in the same run: its direct algorithm, and at fp32 on a 3x3 stride-1 layer its
// Winograd where it has one (jit_wino_4x3 on AVX-512). oneDNN picks its own formats (memory format
// `any`), as its users would; it is a benchmark-only peer and nothing of the library links it.
// GFLOP/s are direct-equivalent (2 x the direct convolution's MACs / time) for every algorithm, and
// "ours / best" compares with the faster of oneDNN's algorithms on the layer (the total likewise,
// layer by layer). LASERNET_CONV=direct|winograd forces the engine's choice (see
// conv_implementations.h).
//
//   conv_layers_vs_onednn [--config models/lasernet-64x512.json] [--threads 1,2] [--seconds 2]
//                         [--precision fp32|bf16] [--layers SUBSTRING]
//
// --layers keeps the layers whose row label (as printed, e.g. "k1x1" or "conv 5->64") contains
// SUBSTRING; the total row then sums those alone.
//
// bf16: bf16 activations and weights on both sides (oneDNN's bf16 primitive), f32 bias, measured
// against the vdpbf16ps peak instead of the FMA one. Prints a Markdown table per thread count;
// ours / oneDNN > 1 means ours is faster.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <oneapi/dnnl/dnnl.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "lasernet/engine/network.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/model_io/file_bytes.h"
#include "peak_fma.h"
#include "peer_support.h"

namespace {

using lasernet::engine::ConvolutionStep;
using lasernet::kernels::AlignedBuffer;
using lasernet::kernels::ConvLayer;

struct Options {
  std::string config = "models/lasernet-64x512.json";
  std::vector<int> threads = {1, 2};
  double seconds = 2.0;  // per layer, per side, split over the rounds
  lasernet::engine::Precision precision = lasernet::engine::Precision::kFp32;
  std::string layers;  // empty: all
};

std::string key_of(const ConvolutionStep& s) {
  const auto& w = s.layer.window;
  std::ostringstream k;
  k << (s.layer.transposed ? "deconv " : "conv ") << w.in_channels << "->" << w.out_channels << " " << w.in_h << "x"
    << w.in_w << " k" << w.kernel_h << "x" << w.kernel_w << " s" << w.stride_h << "," << w.stride_w << " p" << w.pad_h
    << "," << w.pad_w << (s.residual ? " +res" : "") << (s.relu ? " relu" : "");
  return k.str();
}

void fill(float* p, std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) p[i] = u(rng);
}

// `value` printed with `format`, or "-" where it is not positive (a side with no implementation).
std::string positive_or_dash(double value, const char* format) {
  if (!(value > 0.0) || !std::isfinite(value)) return "-";
  char text[32];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

// `elements` random values of `dtype` in a buffer of 4-byte units.
AlignedBuffer random_activations(std::size_t elements, lasernet::kernels::DType dtype, unsigned seed) {
  AlignedBuffer values(elements);
  fill(values.data(), elements, seed);
  if (dtype == lasernet::kernels::DType::kF32) return values;
  AlignedBuffer out((elements + 1) / 2);
  auto* h = reinterpret_cast<lasernet::kernels::Bf16*>(out.data());
  for (std::size_t i = 0; i < elements; ++i) h[i] = lasernet::kernels::float_to_bf16(values.data()[i]);
  return out;
}

struct Ours {
  const lasernet::kernels::ConvImplementation& impl;
  ConvLayer layer;
  AlignedBuffer packed, input, residual, output, workspace;
  lasernet::kernels::ConvTensors t;

  Ours(const ConvolutionStep& s, lasernet::kernels::DType dtype, int threads)
      : impl(lasernet::kernels::choose_conv_implementation(s.layer, dtype)), layer(s.layer) {
    const auto& w = layer.window;
    AlignedBuffer weight(layer.weight_floats()), bias(static_cast<std::size_t>(w.out_channels));
    fill(weight.data(), weight.size(), 1);
    fill(bias.data(), bias.size(), 2);
    packed = AlignedBuffer(impl.packed_floats(layer));
    impl.pack(layer, weight.data(), bias.data(), packed.data());
    const std::size_t outputs = static_cast<std::size_t>(w.out_channels * layer.out_h() * layer.out_w());
    input = random_activations(static_cast<std::size_t>(w.in_channels * w.in_h * w.in_w), dtype, 3);
    output = AlignedBuffer(outputs);
    workspace = AlignedBuffer(impl.workspace_floats(layer, threads));
    t.input = input.data(), t.input_stride = w.in_channels;
    if (s.residual) {
      residual = random_activations(outputs, dtype, 4);
      t.residual = residual.data(), t.residual_stride = w.out_channels;
    }
    t.relu = s.relu;
    t.output = output.data(), t.output_stride = w.out_channels;
    t.output_dtype = dtype;
  }
  void run(int threads) { impl.run(layer, packed.data(), t, workspace.data(), workspace.size(), threads); }
};

struct OneDnn {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream{engine};
  dnnl::primitive primitive;
  std::unordered_map<int, dnnl::memory> args;
  std::string impl;

  OneDnn(const ConvolutionStep& s, lasernet::kernels::DType dtype, dnnl::algorithm algorithm) {
    using namespace dnnl;
    const auto& w = s.layer.window;
    const memory::data_type type = lasernet::bench::onednn_type(dtype);
    const memory::desc src({1, w.in_channels, w.in_h, w.in_w}, type, memory::format_tag::any);
    const memory::desc dst({1, w.out_channels, s.layer.out_h(), s.layer.out_w()}, type, memory::format_tag::any);
    // The residual is the destination's contents, as in place in a network.
    const lasernet::bench::OneDnnConvolution c =
        lasernet::bench::make_onednn_convolution(engine, s.layer, src, dst, s.residual, s.relu, algorithm);
    primitive = c.primitive;
    impl = c.impl;
    args = {{DNNL_ARG_SRC, memory(c.src, engine)},
            {DNNL_ARG_WEIGHTS, memory(c.weights, engine)},
            {DNNL_ARG_BIAS, memory(c.bias, engine)},
            {DNNL_ARG_DST, memory(c.dst, engine)}};
    unsigned seed = 10;
    // Small values: with a sum post-op the destination accumulates over the timed calls.
    for (auto& [id, m] : args) lasernet::bench::fill_onednn_memory(m, seed++, 1e-3f);
  }
  void run() {
    primitive.execute(stream, args);
    stream.wait();
  }
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string name = argv[i], value = argv[i + 1];
    if (name == "--config")
      o.config = value;
    else if (name == "--threads")
      o.threads = lasernet::bench::parse_thread_list(value);
    else if (name == "--seconds")
      o.seconds = std::stod(value);
    else if (name == "--precision")
      o.precision = lasernet::engine::parse_precision(value);
    else if (name == "--layers")
      o.layers = value;
    else
      throw std::invalid_argument("unknown argument '" + name + "'");
  }
  if (argc % 2 == 0) throw std::invalid_argument(std::string("'") + argv[argc - 1] + "' needs a value");
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    const std::string json = lasernet::model_io::read_text_file(o.config);
    const auto config = lasernet::model_io::parse_model_config(json, o.config);
    const std::string weights = lasernet::bench::write_temporary_random_model(json, "layers");
    lasernet::engine::Network net = lasernet::engine::Network::load(weights);
    std::filesystem::remove(weights);
    net.prepare(config.input_height, config.input_width, 1);
    std::vector<ConvolutionStep> distinct;
    std::map<std::string, int> count;
    std::size_t selected = 0;
    for (const ConvolutionStep& s : net.convolution_steps()) {
      const std::string key = key_of(s);
      if (key.find(o.layers) == std::string::npos) continue;
      ++selected;
      if (count[key]++ == 0) distinct.push_back(s);
    }
    if (distinct.empty())
      throw std::invalid_argument("no layer of " + o.config + " matches --layers '" + o.layers + "'");
    const lasernet::kernels::Isa isa = lasernet::kernels::active_isa();
    const bool bf16 = o.precision == lasernet::engine::Precision::kBf16;
    std::printf("%s: %zu convolutions, %zu distinct; %s, %s, oneDNN %d.%d\n", o.config.c_str(),
                net.convolution_steps().size(), distinct.size(), lasernet::kernels::isa_name(isa),
                lasernet::engine::precision_name(o.precision), dnnl_version()->major, dnnl_version()->minor);
    const auto peak_now = [&](int threads) {
      return bf16 ? lasernet::bench::peak_bf16_gflops_now(threads) : lasernet::bench::peak_gflops_now(threads, isa);
    };
    for (int threads : o.threads) {
      omp_set_num_threads(threads);
      const double peak_before = peak_now(threads);
      std::printf(
          "\n%d thread(s)\n\n| layer | n | GMAC | ours | ms | GFLOP/s | of peak | oneDNN direct | ms | GFLOP/s | "
          "oneDNN Winograd | ms | GFLOP/s | ours / best |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
          "| --- | --- | --- | --- |\n",
          threads);
      double ours_total = 0.0, theirs_total = 0.0, macs_total = 0.0;
      struct Row {
        std::string layer, ours, theirs, winograd;
        int count;
        double macs, ours_s, theirs_s, winograd_s;  // winograd_s 0: oneDNN has none for the layer
      };
      std::vector<Row> rows;
      for (const ConvolutionStep& s : distinct) {
        const auto& w = s.layer.window;
        const double macs = static_cast<double>(w.in_channels) * w.out_channels * w.kernel_h * w.kernel_w *
                            (s.layer.transposed ? w.in_h * w.in_w : s.layer.out_h() * s.layer.out_w());
        const lasernet::kernels::DType dtype = lasernet::engine::activation_dtype(o.precision);
        Ours ours(s, dtype, threads);
        OneDnn theirs(s, dtype, dnnl::algorithm::convolution_direct);
        std::optional<OneDnn> winograd;
        if (!bf16 && lasernet::bench::winograd_shape(s.layer)) {
          try {
            winograd.emplace(s, dtype, dnnl::algorithm::convolution_winograd);
          } catch (const dnnl::error&) {
            // oneDNN has no Winograd implementation of this layer on this CPU: the row says so.
          }
        }
        // Alternating rounds, so a drift of the shared machine lands on every side alike.
        constexpr int kRounds = 4;
        std::vector<double> a, b, c;
        for (int r = 0; r < kRounds; ++r) {
          a.push_back(lasernet::bench::time_calls([&] { ours.run(threads); }, o.seconds / kRounds));
          b.push_back(lasernet::bench::time_calls([&] { theirs.run(); }, o.seconds / kRounds));
          if (winograd) c.push_back(lasernet::bench::time_calls([&] { winograd->run(); }, o.seconds / kRounds));
        }
        const auto middle = [](std::vector<double>& v) {
          if (v.empty()) return 0.0;
          std::sort(v.begin(), v.end());
          return (v[1] + v[2]) / 2;
        };
        const double ta = middle(a), tb = middle(b), tc = middle(c);
        const int n = count[key_of(s)];
        ours_total += n * ta, theirs_total += n * (tc > 0.0 ? std::min(tb, tc) : tb), macs_total += n * macs;
        rows.push_back({key_of(s), ours.impl.name, theirs.impl, winograd ? winograd->impl : "-", n, macs, ta, tb, tc});
      }
      const double peak = (peak_before + peak_now(threads)) / 2;
      for (const Row& r : rows) {
        const double ours_gflops = 2 * r.macs / r.ours_s * 1e-9;
        const double best = r.winograd_s > 0.0 ? std::min(r.theirs_s, r.winograd_s) : r.theirs_s;
        const std::string winograd_ms = positive_or_dash(r.winograd_s * 1e3, "%.3f");
        const std::string winograd_gflops = positive_or_dash(2 * r.macs / r.winograd_s * 1e-9, "%.1f");
        std::printf("| %s | %d | %.3f | %s | %.3f | %.1f | %.0f%% | %s | %.3f | %.1f | %s | %s | %s | %.3f |\n",
                    r.layer.c_str(), r.count, r.macs * 1e-9, r.ours.c_str(), r.ours_s * 1e3, ours_gflops,
                    100.0 * ours_gflops / peak, r.theirs.c_str(), r.theirs_s * 1e3, 2 * r.macs / r.theirs_s * 1e-9,
                    r.winograd.c_str(), winograd_ms.c_str(), winograd_gflops.c_str(), best / r.ours_s);
      }
      std::printf(
          "| %s %zu, weighted by count | | %.2f | | %.1f | %.1f | %.0f%% | best of both | %.1f | %.1f | | | | %.3f |\n",
          o.layers.empty() ? "all" : "selected", selected, macs_total * 1e-9, ours_total * 1e3,
          2 * macs_total / ours_total * 1e-9, 100.0 * 2 * macs_total / ours_total * 1e-9 / peak, theirs_total * 1e3,
          2 * macs_total / theirs_total * 1e-9, theirs_total / ours_total);
      std::printf("\n%s peak (%s, %d thread(s)), mean of before and after: %.1f GFLOP/s\n", bf16 ? "vdpbf16ps" : "FMA",
                  lasernet::kernels::isa_name(isa), threads, peak);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "conv_layers_vs_onednn: %s\n", e.what());
    return 1;
  }
  return 0;
}
