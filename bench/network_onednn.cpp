// The whole LaserNet written against oneDNN's primitives, the way a user of the vendor library
// would: NHWC activations, batch norm folded into the weights, weights reordered once to the
// formats oneDNN picks, ReLU and residual add fused as post-ops (the residual summed in place),
// oneDNN's concat and deconvolution primitives, the NCHW input and output reorders timed with the
// rest. In the same process and on the same random weights, lasernet-cpu's engine runs the same
// network; both are timed in alternating rounds beside the FMA peak, and their outputs compared.
// At fp32 a second oneDNN network runs every 3x3 stride-1 convolution with oneDNN's Winograd where
// oneDNN has one (jit_wino_4x3 on AVX-512, in its blocked nChw16c format), direct elsewhere; a
// tensor is reordered between NHWC and the blocked format only where a primitive needs the other
// (each conversion made once, and timed with the rest), and a residual block keeps its sum in
// place where the skip already is in the destination's format. That is the composition a user
// who knows oneDNN would write; LASERNET_CONV=direct|winograd forces the engine's own choice.
// With --precision bf16 both sides run bf16 activations and weights with f32 bias and an f32 head
// output (oneDNN's bf16 primitives, its reorders converting the input and the weights), beside
// the vdpbf16ps peak.
//
//   network_onednn [--config models/lasernet-64x512.json] [--threads 1,2] [--runs 10]
//                  [--precision fp32|bf16]
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <oneapi/dnnl/dnnl.hpp>
#include <optional>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "lasernet/engine/network.h"
#include "lasernet/kernels/batch_norm.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"
#include "peak_fma.h"
#include "peer_support.h"

namespace {

using namespace dnnl;
using tag = memory::format_tag;
using dt = memory::data_type;
using lasernet::model_io::ConvSpec;

struct Tensor {
  memory mem;
  std::int64_t channels = 0, height = 0, width = 0;
};

class OneDnnNetwork {
 public:
  OneDnnNetwork(const lasernet::model_io::NetworkSpec& spec, const lasernet::model_io::WeightFile& weights,
                std::int64_t height, std::int64_t width, dt activations, bool winograd)
      : weights_(weights),
        eps_(static_cast<float>(spec.batch_norm_eps)),
        activations_(activations),
        winograd_(winograd) {
    const memory::desc user_in({1, spec.input_channels, height, width}, dt::f32, tag::nchw);
    user_input_ = memory(user_in, engine_);
    Tensor x = make(spec.input_channels, height, width);
    add("reorder", reorder(user_input_, x.mem), {{DNNL_ARG_FROM, user_input_}, {DNNL_ARG_TO, x.mem}});
    std::map<std::string, Tensor> outputs = {{"input", x}};
    for (const auto& m : spec.modules) {
      Tensor t = outputs.at(m.input);
      if (m.upsample) {
        const Tensor up = conv(*m.upsample, outputs.at(m.coarse), true, nullptr);
        if (up.height != t.height || up.width != t.width)
          throw std::invalid_argument(m.name + ": the up-sampled map needs a crop, which this peer does not write");
        t = concat(t, up);
      }
      for (const auto& b : m.blocks) {
        const Tensor y = conv(b.conv1, t, true, nullptr);
        const Tensor skip = b.projection ? conv(*b.projection, t, false, nullptr) : t;
        t = conv(b.conv2, y, true, &skip);
      }
      outputs[m.name] = t;
    }
    const Tensor head = conv(spec.head, outputs.at(spec.modules.back().name), false, nullptr, dt::f32);
    if (head.mem.get_desc() != nhwc_desc(head, dt::f32))
      throw std::invalid_argument("the head's output is not NHWC, which the final reorder expects");
    user_output_ = memory(memory::desc({1, head.channels, height, width}, dt::f32, tag::nchw), engine_);
    add("reorder", reorder(head.mem, user_output_), {{DNNL_ARG_FROM, head.mem}, {DNNL_ARG_TO, user_output_}});
  }

  void run(const float* input, float* output) {
    user_input_.set_data_handle(const_cast<float*>(input));
    user_output_.set_data_handle(output);
    for (std::size_t i = 0; i < steps_.size(); ++i) steps_[i].execute(stream_, args_[i]);
    stream_.wait();
  }

  // Seconds of one run spent in each kind of primitive, each timed on its own.
  std::map<std::string, double> time_by_kind(const float* input, float* output) {
    user_input_.set_data_handle(const_cast<float*>(input));
    user_output_.set_data_handle(output);
    std::map<std::string, double> seconds;
    for (std::size_t i = 0; i < steps_.size(); ++i) {
      const double start = lasernet::bench::now_seconds();
      steps_[i].execute(stream_, args_[i]);
      stream_.wait();
      seconds[kinds_[i]] += lasernet::bench::now_seconds() - start;
    }
    return seconds;
  }

  int convolutions() const { return convolutions_; }
  int winograd_convolutions() const { return winograd_convolutions_; }

 private:
  Tensor make(std::int64_t c, std::int64_t h, std::int64_t w) { return make(c, h, w, activations_); }
  Tensor make(std::int64_t c, std::int64_t h, std::int64_t w, dt type) {
    return {memory(memory::desc({1, c, h, w}, type, tag::nhwc), engine_), c, h, w};
  }

  static memory::desc nhwc_desc(const Tensor& t, dt type) {
    return memory::desc({1, t.channels, t.height, t.width}, type, tag::nhwc);
  }

  // `t` in the format `desc`: itself, or its copy reordered once (a step of the run) and reused by
  // every later primitive that needs it so.
  Tensor in_format(const Tensor& t, const memory::desc& desc) {
    if (t.mem.get_desc() == desc) return t;
    for (const Conversion& c : conversions_)
      if (c.source == t.mem.get_data_handle() && c.converted.mem.get_desc() == desc) return c.converted;
    const Tensor out = copy_in_format(t, desc);
    conversions_.push_back({t.mem.get_data_handle(), out});
    return out;
  }

  // A fresh copy of `t` in `desc`, for a sum post-op to write into without changing `t`.
  Tensor copy_in_format(const Tensor& t, const memory::desc& desc) {
    Tensor out{memory(desc, engine_), t.channels, t.height, t.width};
    add("reorder", reorder(t.mem, out.mem), {{DNNL_ARG_FROM, t.mem}, {DNNL_ARG_TO, out.mem}});
    return out;
  }

  void add(const std::string& kind, primitive p, std::unordered_map<int, memory> a) {
    kinds_.push_back(kind);
    steps_.push_back(std::move(p));
    args_.push_back(std::move(a));
  }

  // A convolution with its batch norm folded in (in double, as the engine folds it), ReLU and,
  // for a residual block's second convolution, the skip summed into the skip's own buffer. The
  // output is of the activations' type unless `output` says otherwise (the head's f32).
  Tensor conv(const ConvSpec& c, const Tensor& in, bool relu, const Tensor* residual, dt output = dt::undef) {
    const auto& w = weights_.tensor(c.name + ".weight");
    std::vector<float> weight(w.data, w.data + w.numel());
    std::vector<float> bias(static_cast<std::size_t>(c.out_channels), 0.0f);
    if (c.has_bias) {
      const auto& b = weights_.tensor(c.name + ".bias");
      std::copy(b.data, b.data + c.out_channels, bias.begin());
    }
    if (!c.batch_norm.empty()) {
      const lasernet::kernels::BatchNormParams bn{weights_.tensor(c.batch_norm + ".weight").data,
                                                  weights_.tensor(c.batch_norm + ".bias").data,
                                                  weights_.tensor(c.batch_norm + ".running_mean").data,
                                                  weights_.tensor(c.batch_norm + ".running_var").data,
                                                  c.out_channels,
                                                  eps_};
      if (c.transposed)
        lasernet::kernels::fold_batch_norm(bn, weight.data(), c.in_channels, c.kernel_h * c.kernel_w, bias.data());
      else
        lasernet::kernels::fold_batch_norm(bn, weight.data(), 1, c.in_channels * c.kernel_h * c.kernel_w, bias.data());
    }
    lasernet::kernels::ConvLayer layer;
    layer.transposed = c.transposed;
    auto& window = layer.window;
    window.in_channels = c.in_channels, window.in_h = in.height, window.in_w = in.width;
    window.out_channels = c.out_channels;
    window.kernel_h = c.kernel_h, window.kernel_w = c.kernel_w;
    window.stride_h = c.stride_h, window.stride_w = c.stride_w;
    window.pad_h = c.pad_h, window.pad_w = c.pad_w;
    window.output_pad_h = c.output_pad_h, window.output_pad_w = c.output_pad_w;
    const dt out_type = output == dt::undef ? activations_ : output;
    std::optional<lasernet::bench::OneDnnConvolution> winograd;
    if (winograd_ && lasernet::bench::winograd_shape(layer)) {
      const memory::desc src_any({1, c.in_channels, in.height, in.width}, activations_, tag::any);
      const memory::desc dst_any({1, c.out_channels, layer.out_h(), layer.out_w()}, out_type, tag::any);
      try {
        winograd = lasernet::bench::make_onednn_convolution(engine_, layer, src_any, dst_any, residual != nullptr, relu,
                                                            algorithm::convolution_winograd);
      } catch (const dnnl::error&) {
        // No Winograd implementation of this layer here: it runs direct.
      }
    }
    Tensor source, out;
    ++convolutions_;
    if (winograd) {
      ++winograd_convolutions_;
      source = in_format(in, winograd->src);
      if (residual == nullptr)
        out = Tensor{memory(winograd->dst, engine_), c.out_channels, layer.out_h(), layer.out_w()};
      else if (residual->mem.get_desc() == winograd->dst)
        out = *residual;
      else
        out = copy_in_format(*residual, winograd->dst);
    } else {
      source = in_format(in, nhwc_desc(in, activations_));
      out = residual != nullptr ? in_format(*residual, nhwc_desc(*residual, out_type))
                                : make(c.out_channels, layer.out_h(), layer.out_w(), out_type);
    }
    const lasernet::bench::OneDnnConvolution conv =
        winograd ? *winograd
                 : lasernet::bench::make_onednn_convolution(engine_, layer, source.mem.get_desc(), out.mem.get_desc(),
                                                            residual != nullptr, relu);
    const memory::dims wdims{c.out_channels, c.in_channels, c.kernel_h, c.kernel_w};
    // PyTorch's layouts: Conv2d [out, in, kh, kw], ConvTranspose2d [in, out, kh, kw].
    memory user_weights(memory::desc(wdims, dt::f32, c.transposed ? tag::iohw : tag::oihw), engine_, weight.data());
    memory packed(conv.weights, engine_);
    reorder(user_weights, packed).execute(stream_, user_weights, packed);
    memory bias_mem(conv.bias, engine_);
    std::copy(bias.begin(), bias.end(), static_cast<float*>(bias_mem.get_data_handle()));
    stream_.wait();
    add(std::string(c.transposed ? "deconvolution " : "convolution ") + conv.impl, conv.primitive,
        {{DNNL_ARG_SRC, source.mem}, {DNNL_ARG_WEIGHTS, packed}, {DNNL_ARG_BIAS, bias_mem}, {DNNL_ARG_DST, out.mem}});
    // A sum in place changed the buffer: its earlier conversions hold what it was.
    void* written = out.mem.get_data_handle();
    conversions_.erase(std::remove_if(conversions_.begin(), conversions_.end(),
                                      [&](const Conversion& c) { return c.source == written; }),
                       conversions_.end());
    return out;
  }

  Tensor concat(const Tensor& a_any, const Tensor& b_any) {
    const Tensor a = in_format(a_any, nhwc_desc(a_any, activations_));
    const Tensor b = in_format(b_any, nhwc_desc(b_any, activations_));
    const Tensor out = make(a.channels + b.channels, a.height, a.width);
    const dnnl::concat::primitive_desc pd(out.mem.get_desc(), 1, {a.mem.get_desc(), b.mem.get_desc()}, engine_);
    add("concat", dnnl::concat(pd),
        {{DNNL_ARG_MULTIPLE_SRC, a.mem}, {DNNL_ARG_MULTIPLE_SRC + 1, b.mem}, {DNNL_ARG_DST, out.mem}});
    return out;
  }

  struct Conversion {
    void* source;
    Tensor converted;
  };

  const lasernet::model_io::WeightFile& weights_;
  float eps_;
  dt activations_;
  bool winograd_;
  std::vector<Conversion> conversions_;
  int convolutions_ = 0, winograd_convolutions_ = 0;
  dnnl::engine engine_{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream_{engine_};
  memory user_input_, user_output_;
  std::vector<primitive> steps_;
  std::vector<std::string> kinds_;
  std::vector<std::unordered_map<int, memory>> args_;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string config_path = "models/lasernet-64x512.json";
    std::vector<int> thread_counts = {1, 2};
    int runs = 10;
    lasernet::engine::GraphOptions options;
    if (argc % 2 == 0) throw std::invalid_argument(std::string("'") + argv[argc - 1] + "' needs a value");
    for (int i = 1; i + 1 < argc; i += 2) {
      const std::string name = argv[i], value = argv[i + 1];
      if (name == "--config")
        config_path = value;
      else if (name == "--threads")
        thread_counts = lasernet::bench::parse_thread_list(value);
      else if (name == "--runs")
        runs = std::stoi(value);
      else if (name == "--precision")
        options.precision = lasernet::engine::parse_precision(value);
      else
        throw std::invalid_argument("unknown argument '" + name + "'");
    }
    const std::string json = lasernet::model_io::read_text_file(config_path);
    const auto config = lasernet::model_io::parse_model_config(json, config_path);
    const std::string path = lasernet::bench::write_temporary_random_model(json, "network");
    const auto weights = lasernet::model_io::WeightFile::open(path);
    lasernet::engine::Network ours = lasernet::engine::Network::load(path, options);
    const bool bf16 = options.precision == lasernet::engine::Precision::kBf16;
    std::filesystem::remove(path);
    const std::int64_t h = config.input_height, w = config.input_width;
    const int max_threads = *std::max_element(thread_counts.begin(), thread_counts.end());
    ours.prepare(h, w, max_threads);

    std::vector<float> input(static_cast<std::size_t>(ours.input_channels() * h * w));
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (float& x : input) x = u(rng);
    const std::size_t out_floats = static_cast<std::size_t>(ours.output_channels() * h * w);
    std::vector<float> a(out_floats), b(out_floats);
    const lasernet::kernels::Isa isa = lasernet::kernels::active_isa();
    std::printf("LaserNet %lldx%lld (%s), %.2f GMAC, %s, %s; oneDNN %d.%d\n\n", static_cast<long long>(h),
                static_cast<long long>(w), config_path.c_str(), ours.macs() * 1e-9, lasernet::kernels::isa_name(isa),
                lasernet::engine::precision_name(options.precision), dnnl_version()->major, dnnl_version()->minor);
    std::printf(
        "| threads | lasernet-cpu ms | oneDNN direct ms | oneDNN Winograd ms | best oneDNN / ours | %s peak GFLOP/s | "
        "%s direct floor ms | ours of floor | oneDNN direct of floor | max rel diff (direct, Winograd) |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        bf16 ? "vdpbf16ps" : "FMA", bf16 ? "BF16" : "FP32");
    const auto peak_now = [&](int threads) {
      return bf16 ? lasernet::bench::peak_bf16_gflops_now(threads) : lasernet::bench::peak_gflops_now(threads, isa);
    };
    // The largest |ours - theirs| relative to the largest |ours|.
    const auto relative_difference = [&](const std::vector<float>& ours_out, const std::vector<float>& theirs_out) {
      float scale = 0.0f, diff = 0.0f;
      for (std::size_t i = 0; i < out_floats; ++i) {
        scale = std::max(scale, std::fabs(ours_out[i]));
        diff = std::max(diff, std::fabs(ours_out[i] - theirs_out[i]));
      }
      return diff / scale;
    };
    std::vector<std::string> breakdown;
    const dt activations = lasernet::bench::onednn_type(lasernet::engine::activation_dtype(options.precision));
    for (int threads : thread_counts) {
      // oneDNN fixes a primitive's thread count when it is created.
      omp_set_num_threads(threads);
      const auto spec = lasernet::model_io::network_spec(config);
      OneDnnNetwork direct(spec, weights, h, w, activations, false);
      // oneDNN's Winograd is fp32 only.
      std::optional<OneDnnNetwork> winograd;
      if (!bf16) winograd.emplace(spec, weights, h, w, activations, true);
      std::vector<float> c(out_floats);
      ours.run(input.data(), a.data(), threads);
      direct.run(input.data(), b.data());
      if (winograd) winograd->run(input.data(), c.data());
      const float diff_direct = relative_difference(a, b);
      const float diff_winograd = winograd ? relative_difference(a, c) : 0.0f;
      const double peak_before = peak_now(threads);
      std::vector<double> ta, tb, tc;
      for (int r = 0; r < runs; ++r) {
        double t0 = lasernet::bench::now_seconds();
        ours.run(input.data(), a.data(), threads);
        ta.push_back(lasernet::bench::now_seconds() - t0);
        t0 = lasernet::bench::now_seconds();
        direct.run(input.data(), b.data());
        tb.push_back(lasernet::bench::now_seconds() - t0);
        if (winograd) {
          t0 = lasernet::bench::now_seconds();
          winograd->run(input.data(), c.data());
          tc.push_back(lasernet::bench::now_seconds() - t0);
        }
      }
      const double peak = (peak_before + peak_now(threads)) / 2;
      const double floor_s = 2.0 * ours.macs() / (peak * 1e9);
      const double ma = median(ta), mb = median(tb), mc = winograd ? median(tc) : 0.0;
      const double best = winograd ? std::min(mb, mc) : mb;
      char winograd_ms[32] = "-", winograd_diff[32] = "-";
      if (winograd) {
        std::snprintf(winograd_ms, sizeof winograd_ms, "%.1f", mc * 1e3);
        std::snprintf(winograd_diff, sizeof winograd_diff, "%.1e", diff_winograd);
      }
      std::printf("| %d | %.1f | %.1f | %s | %.2fx | %.1f | %.1f | %.0f%% | %.0f%% | %.1e, %s |\n", threads, ma * 1e3,
                  mb * 1e3, winograd_ms, best / ma, peak, floor_s * 1e3, 100 * floor_s / ma, 100 * floor_s / mb,
                  diff_direct, winograd_diff);
      for (const auto& [kind, seconds] : direct.time_by_kind(input.data(), b.data()))
        breakdown.push_back(std::to_string(threads) + " thread(s), direct: " + kind + " " +
                            std::to_string(seconds * 1e3) + " ms");
      if (winograd && threads == thread_counts.front())
        breakdown.push_back("oneDNN's Winograd network: " + std::to_string(winograd->winograd_convolutions()) + " of " +
                            std::to_string(winograd->convolutions()) + " convolutions on Winograd");
      if (winograd)
        for (const auto& [kind, seconds] : winograd->time_by_kind(input.data(), c.data()))
          breakdown.push_back(std::to_string(threads) + " thread(s), Winograd: " + kind + " " +
                              std::to_string(seconds * 1e3) + " ms");
    }
    std::printf("\noneDNN's run by primitive kind, each step timed on its own:\n");
    for (const std::string& line : breakdown) std::printf("  %s\n", line.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "network_onednn: %s\n", e.what());
    return 1;
  }
  return 0;
}
