// The whole LaserNet written against oneDNN's primitives, the way a user of the vendor library
// would: NHWC activations, batch norm folded into the weights, weights reordered once to the
// formats oneDNN picks, ReLU and residual add fused as post-ops (the residual summed in place),
// oneDNN's concat and deconvolution primitives, the NCHW input and output reorders timed with the
// rest. In the same process and on the same random weights, lasernet-cpu's engine runs the same
// network; both are timed in alternating rounds beside the FMA peak, and their outputs compared.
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
                std::int64_t height, std::int64_t width, dt activations)
      : weights_(weights), eps_(static_cast<float>(spec.batch_norm_eps)), activations_(activations) {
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

 private:
  Tensor make(std::int64_t c, std::int64_t h, std::int64_t w) { return make(c, h, w, activations_); }
  Tensor make(std::int64_t c, std::int64_t h, std::int64_t w, dt type) {
    return {memory(memory::desc({1, c, h, w}, type, tag::nhwc), engine_), c, h, w};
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
    const Tensor out = residual != nullptr ? *residual
                                           : make(c.out_channels, layer.out_h(), layer.out_w(),
                                                  output == dt::undef ? activations_ : output);
    const lasernet::bench::OneDnnConvolution conv = lasernet::bench::make_onednn_convolution(
        engine_, layer, in.mem.get_desc(), out.mem.get_desc(), residual != nullptr, relu);
    const memory::dims wdims{c.out_channels, c.in_channels, c.kernel_h, c.kernel_w};
    // PyTorch's layouts: Conv2d [out, in, kh, kw], ConvTranspose2d [in, out, kh, kw].
    memory user_weights(memory::desc(wdims, dt::f32, c.transposed ? tag::iohw : tag::oihw), engine_, weight.data());
    memory packed(conv.weights, engine_);
    reorder(user_weights, packed).execute(stream_, user_weights, packed);
    memory bias_mem(conv.bias, engine_);
    std::copy(bias.begin(), bias.end(), static_cast<float*>(bias_mem.get_data_handle()));
    stream_.wait();
    add(std::string(c.transposed ? "deconvolution " : "convolution ") + conv.impl, conv.primitive,
        {{DNNL_ARG_SRC, in.mem}, {DNNL_ARG_WEIGHTS, packed}, {DNNL_ARG_BIAS, bias_mem}, {DNNL_ARG_DST, out.mem}});
    return out;
  }

  Tensor concat(const Tensor& a, const Tensor& b) {
    const Tensor out = make(a.channels + b.channels, a.height, a.width);
    const dnnl::concat::primitive_desc pd(out.mem.get_desc(), 1, {a.mem.get_desc(), b.mem.get_desc()}, engine_);
    add("concat", dnnl::concat(pd),
        {{DNNL_ARG_MULTIPLE_SRC, a.mem}, {DNNL_ARG_MULTIPLE_SRC + 1, b.mem}, {DNNL_ARG_DST, out.mem}});
    return out;
  }

  const lasernet::model_io::WeightFile& weights_;
  float eps_;
  dt activations_;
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
        "| threads | lasernet-cpu ms | oneDNN primitives ms | oneDNN / ours | %s peak GFLOP/s | %s floor ms | "
        "ours of floor | oneDNN of floor | max rel diff |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        bf16 ? "vdpbf16ps" : "FMA", bf16 ? "BF16" : "FP32");
    const auto peak_now = [&](int threads) {
      return bf16 ? lasernet::bench::peak_bf16_gflops_now(threads) : lasernet::bench::peak_gflops_now(threads, isa);
    };
    std::vector<std::string> breakdown;
    for (int threads : thread_counts) {
      // oneDNN fixes a primitive's thread count when it is created.
      omp_set_num_threads(threads);
      OneDnnNetwork theirs(lasernet::model_io::network_spec(config), weights, h, w,
                           lasernet::bench::onednn_type(lasernet::engine::activation_dtype(options.precision)));
      ours.run(input.data(), a.data(), threads);
      theirs.run(input.data(), b.data());
      float scale = 0.0f, diff = 0.0f;
      for (std::size_t i = 0; i < out_floats; ++i) {
        scale = std::max(scale, std::fabs(a[i]));
        diff = std::max(diff, std::fabs(a[i] - b[i]));
      }
      const double peak_before = peak_now(threads);
      std::vector<double> ta, tb;
      for (int r = 0; r < runs; ++r) {
        double t0 = lasernet::bench::now_seconds();
        ours.run(input.data(), a.data(), threads);
        ta.push_back(lasernet::bench::now_seconds() - t0);
        t0 = lasernet::bench::now_seconds();
        theirs.run(input.data(), b.data());
        tb.push_back(lasernet::bench::now_seconds() - t0);
      }
      const double peak = (peak_before + peak_now(threads)) / 2;
      const double floor_s = 2.0 * ours.macs() / (peak * 1e9);
      const double ma = median(ta), mb = median(tb);
      std::printf("| %d | %.1f | %.1f | %.2fx | %.1f | %.1f | %.0f%% | %.0f%% | %.1e |\n", threads, ma * 1e3, mb * 1e3,
                  mb / ma, peak, floor_s * 1e3, 100 * floor_s / ma, 100 * floor_s / mb, diff / scale);
      for (const auto& [kind, seconds] : theirs.time_by_kind(input.data(), b.data()))
        breakdown.push_back(std::to_string(threads) + " thread(s): " + kind + " " + std::to_string(seconds * 1e3) +
                            " ms");
    }
    std::printf("\noneDNN's run by primitive kind, each step timed on its own:\n");
    for (const std::string& line : breakdown) std::printf("  %s\n", line.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "network_onednn: %s\n", e.what());
    return 1;
  }
  return 0;
}
