#include "lasernet/engine/network.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>
#include <new>
#include <stdexcept>

#include "graph.h"
#include "graph_builder.h"
#include "lasernet/kernels/batch_norm.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/elementwise.h"
#include "lasernet/kernels/reorder.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/network_spec.h"
#include "memory_planner.h"
#include "passes.h"

namespace lasernet::engine {
namespace {

// One executed kernel call. A concat copy writes `in0` into channels from `channel_offset` of `out`.
// The strides are the NHWC pixel strides of the values, resolved once storage is planned.
struct Step {
  NodeKind kind = NodeKind::kInput;
  int node = -1;
  int out = -1, in0 = -1, in1 = -1, residual = -1;
  std::int64_t channel_offset = 0;
  kernels::ConvLayer layer;
  std::int64_t out_stride = 0, in0_stride = 0, in1_stride = 0, residual_stride = 0;
};

const kernels::Layout* layout_restriction(LayoutChoice choice) {
  static const kernels::Layout nchw = kernels::Layout::kNchw, nhwc = kernels::Layout::kNhwc;
  switch (choice) {
    case LayoutChoice::kNchw:
      return &nchw;
    case LayoutChoice::kNhwc:
      return &nhwc;
    case LayoutChoice::kAuto:
      break;
  }
  return nullptr;
}

}  // namespace

kernels::DType activation_dtype(Precision precision) {
  switch (precision) {
    case Precision::kBf16:
      return kernels::DType::kBf16;
    case Precision::kInt8:
      return kernels::DType::kU8;
    case Precision::kFp32:
      break;
  }
  return kernels::DType::kF32;
}

const char* precision_name(Precision precision) {
  switch (precision) {
    case Precision::kBf16:
      return "bf16";
    case Precision::kInt8:
      return "int8";
    case Precision::kFp32:
      break;
  }
  return "fp32";
}

Precision parse_precision(const std::string& text) {
  if (text == "fp32") return Precision::kFp32;
  if (text == "bf16") return Precision::kBf16;
  if (text == "int8") return Precision::kInt8;
  throw std::invalid_argument("unknown precision '" + text + "': expected fp32, bf16 or int8");
}

struct Network::Impl {
  model_io::WeightFile weights;
  GraphOptions options;
  Graph graph;

  std::int64_t height = 0, width = 0;
  int max_threads = 0;
  std::vector<Shape> shapes;
  std::vector<int> root;                    // storage owner of each value
  std::vector<std::size_t> offset_in_root;  // elements from the owner's start (all share its type)
  std::vector<std::size_t> root_offset;     // arena offset of each owner, in bytes
  // Each value's owner and its offset in it, resolved once by prepare() so run() does not walk the
  // alias chains on every step.
  std::vector<int> resolved_owner;
  std::vector<std::size_t> resolved_offset;
  std::vector<Step> steps;
  kernels::AlignedBuffer arena, workspace;
  MemoryReport report;
  std::int64_t macs = 0;

  Impl(model_io::WeightFile w, const GraphOptions& o) : weights(std::move(w)), options(o) {
    graph = build_graph(model_io::graph_spec(weights.config()), weights);
    if (options.fold_batch_norm) fold_batch_norms(graph);
    if (options.fuse_epilogue) fuse_epilogues(graph);
    try {
      if (options.precision == Precision::kInt8) {
        if (weights.activation_scales().empty())
          throw std::invalid_argument(weights.source() +
                                      " has no activation scales: calibrate it with lasernet-quantize first");
        plan_int8_convolutions(graph, weights.activation_scales(), layout_restriction(options.layout));
      } else {
        plan_convolutions(graph, activation_dtype(options.precision), layout_restriction(options.layout));
      }
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("precision ") + precision_name(options.precision) + ": " + e.what());
    }
    assign_layouts(graph);
    std::size_t owned = 0;
    for (const auto& buffer : graph.owned) owned += buffer->size() * sizeof(float);
    report.weight_bytes = weights.size_bytes() + owned;
  }

  ValueDesc value(int v) const { return {graph.nodes[v].dtype, graph.nodes[v].layout, shapes[v]}; }

  bool external(int v) const { return v == graph.input || v == graph.output; }

  void place(int child, int parent, std::size_t offset) {
    root[child] = parent;
    offset_in_root[child] = offset;
  }

  // Decides which values live inside another's storage: an identity crop's source inside the crop,
  // and a concatenation's inputs inside their channel slices. Returns, per concat, which inputs
  // still need copying.
  std::vector<std::vector<bool>> place_values(const std::vector<int>& order) {
    const std::size_t n = graph.nodes.size();
    root.assign(n, -1);
    offset_in_root.assign(n, 0);
    std::vector<std::vector<bool>> copy_needed(n);
    const std::vector<std::vector<int>> users = graph.users();
    for (int id : order) {
      const Node& node = graph.nodes[id];
      if (node.kind == NodeKind::kCrop) {
        const int src = node.inputs[0];
        const bool identity = shapes[src].height == shapes[id].height && shapes[src].width == shapes[id].width;
        if (options.concat_in_place && identity && !external(src) && root[src] < 0 && users[src].size() == 1)
          place(src, id, 0);
      } else if (node.kind == NodeKind::kConcat) {
        copy_needed[id].assign(node.inputs.size(), true);
        std::size_t channel = 0;
        for (std::size_t k = 0; k < node.inputs.size(); ++k) {
          const int v = node.inputs[k];
          bool repeated = false;
          for (std::size_t j = 0; j < k; ++j) repeated = repeated || node.inputs[j] == v;
          // An NCHW slice starts `channel` planes in; an NHWC one `channel` floats into each pixel.
          const std::size_t plane = static_cast<std::size_t>(shapes[id].height * shapes[id].width);
          const std::size_t offset = node.layout == kernels::Layout::kNhwc ? channel : channel * plane;
          if (options.concat_in_place && !external(v) && root[v] < 0 && !repeated) {
            place(v, id, offset);
            copy_needed[id][k] = false;
          }
          channel += static_cast<std::size_t>(shapes[v].channels);
        }
      }
    }
    return copy_needed;
  }

  void refuse_beyond_memory(std::int64_t h, std::int64_t w, std::size_t bytes) const {
    double limit = static_cast<double>(options.max_memory_bytes);
    const char* whose = "the configured limit (GraphOptions::max_memory_bytes)";
    if (options.max_memory_bytes == 0) {
      const long pages = ::sysconf(_SC_PHYS_PAGES), page_size = ::sysconf(_SC_PAGESIZE);
      if (pages <= 0 || page_size <= 0) return;  // unknown: let the allocation itself decide
      limit = static_cast<double>(pages) * static_cast<double>(page_size);
      whose = "this machine's memory";
    }
    if (static_cast<double>(bytes) <= limit) return;
    char message[320];
    std::snprintf(message, sizeof message,
                  "prepare: a %lldx%lld input needs %.3f GiB of activations and workspace, more than %s, %.3f GiB",
                  static_cast<long long>(h), static_cast<long long>(w), static_cast<double>(bytes) / (1 << 30), whose,
                  limit / (1 << 30));
    throw std::invalid_argument(message);
  }

  int owner(int v) const {
    while (root[v] >= 0) v = root[v];
    return v;
  }
  std::size_t offset_to_owner(int v) const {
    std::size_t offset = 0;
    for (; root[v] >= 0; v = root[v]) offset += offset_in_root[v];
    return offset;
  }

  static void check_prepare_arguments(std::int64_t h, std::int64_t w, int threads) {
    if (threads < 1 || threads > kMaxThreads)
      throw std::invalid_argument("prepare: max_threads must be 1 to " + std::to_string(kMaxThreads) + ", got " +
                                  std::to_string(threads));
    if (h < 1 || w < 1)
      throw std::invalid_argument("prepare: input size " + std::to_string(h) + "x" + std::to_string(w) + " is empty");
    if (h > model_io::kMaxInputHeight || w > model_io::kMaxInputWidth)
      throw std::invalid_argument("prepare: input size " + std::to_string(h) + "x" + std::to_string(w) +
                                  " exceeds the largest range image taken, " +
                                  std::to_string(model_io::kMaxInputHeight) + "x" +
                                  std::to_string(model_io::kMaxInputWidth));
  }

  // The kernel call (or calls, for a concatenation's copies) of one node; nothing for nodes whose
  // value already sits where it is read. Returns the workspace the call needs.
  std::size_t add_steps(int id, const std::vector<std::vector<bool>>& copy_needed, int threads) {
    const Node& node = graph.nodes[id];
    Step s;
    s.kind = node.kind;
    s.node = id;
    s.out = id;
    if (!node.inputs.empty()) s.in0 = node.inputs[0];
    std::size_t workspace_floats = 0;
    switch (node.kind) {
      case NodeKind::kInput:
        return 0;
      case NodeKind::kConv:
      case NodeKind::kConvTranspose:
        s.layer.transposed = node.kind == NodeKind::kConvTranspose;
        s.layer.window = node.window;
        s.layer.quantization = node.quantization;
        s.layer.window.in_h = shapes[s.in0].height;
        s.layer.window.in_w = shapes[s.in0].width;
        s.residual = node.residual;
        workspace_floats = node.implementation->workspace_floats(s.layer, threads);
        macs += step_macs(s);
        break;
      case NodeKind::kAdd:
        s.in1 = node.inputs[1];
        break;
      case NodeKind::kCrop:
        if (owner(s.in0) == owner(id)) return 0;  // identity crop: the source already is the crop
        break;
      case NodeKind::kConcat: {
        std::int64_t channel = 0;
        for (std::size_t k = 0; k < node.inputs.size(); ++k) {
          if (copy_needed[id][k]) {
            Step copy = s;
            copy.in0 = node.inputs[k];
            copy.channel_offset = channel;
            steps.push_back(copy);
          }
          channel += shapes[node.inputs[k]].channels;
        }
        return 0;
      }
      case NodeKind::kBatchNorm:
      case NodeKind::kRelu:
      case NodeKind::kReorder:
        break;
    }
    steps.push_back(s);
    return workspace_floats;
  }

  // Offsets of every storage owner in one arena, from their lifetimes over the steps that write or
  // read any value they hold; fills root_offset and the resolved owner and offset of every value.
  ArenaPlan plan_memory(std::size_t& sum_intermediate_bytes) {
    std::vector<int> first(graph.nodes.size(), -1), last(graph.nodes.size(), -1);
    for (std::size_t i = 0; i < steps.size(); ++i)
      for (int v : {steps[i].out, steps[i].in0, steps[i].in1, steps[i].residual}) {
        if (v < 0) continue;
        const int o = owner(v), step = static_cast<int>(i);
        if (first[o] < 0 || step < first[o]) first[o] = step;
        last[o] = std::max(last[o], step);
      }
    std::vector<int> owners;
    std::vector<Lifetime> lifetimes;
    sum_intermediate_bytes = 0;
    for (std::size_t v = 0; v < graph.nodes.size(); ++v) {
      if (graph.nodes[v].removed || external(static_cast<int>(v))) continue;
      const std::size_t bytes = value(static_cast<int>(v)).bytes();
      sum_intermediate_bytes += bytes;
      if (root[v] >= 0 || first[v] < 0) continue;
      owners.push_back(static_cast<int>(v));
      lifetimes.push_back({bytes, first[v], last[v]});
    }
    const ArenaPlan plan = plan_arena(lifetimes, kernels::kAlignmentFloats * sizeof(float));
    root_offset.assign(graph.nodes.size(), 0);
    for (std::size_t i = 0; i < owners.size(); ++i) root_offset[owners[i]] = plan.offsets[i];
    resolved_owner.assign(graph.nodes.size(), -1);
    resolved_offset.assign(graph.nodes.size(), 0);
    for (std::size_t v = 0; v < graph.nodes.size(); ++v) {
      resolved_owner[v] = owner(static_cast<int>(v));
      resolved_offset[v] = offset_to_owner(static_cast<int>(v));
    }
    for (Step& s : steps) {
      s.out_stride = pixel_stride(s.out);
      s.in0_stride = pixel_stride(s.in0);
      s.in1_stride = pixel_stride(s.in1);
      s.residual_stride = pixel_stride(s.residual);
    }
    return plan;
  }

  // Floats between an NHWC value's pixels: the channels of the value whose storage holds it.
  std::int64_t pixel_stride(int v) const { return v < 0 ? 0 : shapes[resolved_owner[v]].channels; }

  void prepare(std::int64_t h, std::int64_t w, int threads) {
    check_prepare_arguments(h, w, threads);
    // Unprepared until this call succeeds: a refused size must not leave run() with the steps of
    // the new size over the arena of the old one.
    max_threads = 0;
    shapes = infer_shapes(graph, h, w);
    const std::vector<int> order = graph.execution_order();
    const std::vector<std::vector<bool>> copy_needed = place_values(order);
    steps.clear();
    macs = 0;
    std::size_t workspace_floats = 0;
    for (int id : order) workspace_floats = std::max(workspace_floats, add_steps(id, copy_needed, threads));
    std::size_t sum_intermediate = 0;
    const ArenaPlan plan = plan_memory(sum_intermediate);
    refuse_beyond_memory(h, w, plan.arena_bytes + workspace_floats * sizeof(float));
    try {
      arena = kernels::AlignedBuffer((plan.arena_bytes + sizeof(float) - 1) / sizeof(float));
      workspace = kernels::AlignedBuffer(workspace_floats);
    } catch (const std::bad_alloc&) {
      model_io::throw_out_of_memory("the network at " + std::to_string(h) + "x" + std::to_string(w),
                                    plan.arena_bytes + workspace_floats * sizeof(float),
                                    "for its activations and convolution workspace");
    }
    report.arena_bytes = plan.arena_bytes;
    report.sum_intermediate_bytes = sum_intermediate;
    report.workspace_bytes = workspace_floats * sizeof(float);
    height = h;
    width = w;
    max_threads = threads;
    // Starts the OpenMP team now, so run() never pays (or allocates for) thread creation.
#pragma omp parallel num_threads(threads)
    { (void)omp_get_thread_num(); }
  }

  void* pointer(int v, const float* input, float* output) {
    const int o = resolved_owner[v];
    char* base = o == graph.input    ? reinterpret_cast<char*>(const_cast<float*>(input))
                 : o == graph.output ? reinterpret_cast<char*>(output)
                                     : reinterpret_cast<char*>(arena.data()) + root_offset[o];
    return base + resolved_offset[v] * kernels::dtype_bytes(graph.nodes[o].dtype);
  }
  float* f32_pointer(int v, const float* input, float* output) {
    return static_cast<float*>(pointer(v, input, output));
  }

  void run(const float* input, float* output, int threads) {
    check_run_arguments(input, output, threads);
    for (const Step& s : steps) run_step(s, input, output, threads);
  }

  void check_run_arguments(const float* input, const float* output, int threads) const {
    if (max_threads == 0) throw std::logic_error("run: call prepare() first");
    if (threads < 1 || threads > max_threads)
      throw std::invalid_argument("run: " + std::to_string(threads) +
                                  " threads requested, prepare() planned for 1 to " + std::to_string(max_threads));
    if (input == nullptr || output == nullptr) throw std::invalid_argument("run: input and output must not be null");
  }

  std::int64_t step_macs(const Step& s) const {
    if (s.kind != NodeKind::kConv && s.kind != NodeKind::kConvTranspose) return 0;
    const kernels::ConvTranspose2dShape& w = s.layer.window;
    return s.layer.transposed ? shapes[s.in0].elements() * w.out_channels * w.kernel_h * w.kernel_w
                              : shapes[s.out].elements() * s.layer.conv_shape().patch_size();
  }

  void run_step(const Step& s, const float* input, float* output, int threads) {
    const Node& node = graph.nodes[s.node];
    void* out = pointer(s.out, input, output);
    const void* in = pointer(s.in0, input, output);
    const Shape& shape = shapes[s.out];
    const bool nhwc = node.layout == kernels::Layout::kNhwc;
    const std::int64_t pixels = shape.height * shape.width;
    // Batch norm, ReLU and add are fp32 (assign_layouts converts their inputs); the copies move
    // elements of any type.
    float* out_f32 = static_cast<float*>(out);
    const float* in_f32 = static_cast<const float*>(in);
    switch (s.kind) {
      case NodeKind::kConv:
      case NodeKind::kConvTranspose: {
        kernels::ConvTensors t;
        t.input = in, t.input_stride = s.in0_stride;
        if (s.residual >= 0) {
          t.residual = pointer(s.residual, input, output), t.residual_stride = s.residual_stride;
          t.residual_dtype = node.residual_dtype;
        }
        t.relu = node.relu;
        t.output = out, t.output_stride = s.out_stride;
        t.output_dtype = node.dtype;
        node.implementation->run(s.layer, node.packed, t, workspace.data(), workspace.size(), threads);
        break;
      }
      case NodeKind::kBatchNorm: {
        const kernels::BatchNormParams bn{node.gamma, node.beta, node.mean, node.var, shape.channels, node.eps};
        if (nhwc) {
          kernels::batch_norm_nhwc(bn, in_f32, s.in0_stride, out_f32, s.out_stride, pixels, threads);
        } else {
          kernels::batch_norm_inference(bn, in_f32, out_f32, 1, pixels, threads);
        }
        break;
      }
      case NodeKind::kRelu:
        if (nhwc) {
          kernels::relu_nhwc(in_f32, s.in0_stride, out_f32, s.out_stride, shape.channels, pixels, threads);
        } else {
          kernels::relu(in_f32, out_f32, shape.elements(), threads);
        }
        break;
      case NodeKind::kAdd: {
        const float* in1 = f32_pointer(s.in1, input, output);
        if (nhwc) {
          kernels::add_nhwc(in_f32, s.in0_stride, in1, s.in1_stride, out_f32, s.out_stride, shape.channels, pixels,
                            false, threads);
        } else {
          kernels::add(in_f32, in1, out_f32, shape.elements(), false, threads);
        }
        break;
      }
      case NodeKind::kCrop:
      case NodeKind::kConcat: {
        const Shape& src = shapes[s.in0];
        if (nhwc) {
          char* slice = static_cast<char*>(out) + s.channel_offset * kernels::dtype_bytes(node.dtype);
          kernels::copy_window_nhwc(in, s.in0_stride, src.channels, src.height, src.width, slice, s.out_stride,
                                    shape.height, shape.width, node.dtype, threads);
        } else {
          kernels::copy_window(in_f32, src.channels, src.height, src.width, out_f32 + s.channel_offset * pixels,
                               shape.height, shape.width, threads);
        }
        break;
      }
      case NodeKind::kReorder: {
        const Node& source = graph.nodes[s.in0];
        kernels::reorder(in, {source.layout, source.dtype, s.in0_stride, source.scales}, out,
                         {node.layout, node.dtype, s.out_stride, node.scales}, shape.channels, shape.height,
                         shape.width, threads);
        break;
      }
      case NodeKind::kInput:
        break;
    }
  }

  std::string describe(const Step& s) const {
    const Node& node = graph.nodes[s.node];
    const Shape& shape = shapes[s.out];
    std::string line = std::string(node_kind_name(s.kind)) + " " + node.name + "  " + std::to_string(shape.channels) +
                       "x" + std::to_string(shape.height) + "x" + std::to_string(shape.width) + " " +
                       kernels::layout_name(node.layout) + " " + kernels::dtype_name(node.dtype);
    if (node.implementation != nullptr) line += std::string(" ") + node.implementation->name;
    return line;
  }

  // The convolution that produces the graph's output, behind the reorders to NCHW fp32.
  int head() const {
    int v = graph.output;
    while (graph.nodes[v].kind == NodeKind::kReorder) v = graph.nodes[v].inputs[0];
    return v;
  }

  std::vector<QuantizableValue> quantizable_values(std::vector<int>* nodes = nullptr) const {
    const std::vector<bool> never_negative = never_negative_values(graph);
    std::vector<QuantizableValue> values;
    for (int id : graph.execution_order()) {
      const Node& n = graph.nodes[id];
      if ((n.kind != NodeKind::kConv && n.kind != NodeKind::kConvTranspose) || id == head()) continue;
      values.push_back({n.name, never_negative[id], n.window.out_channels});
      if (nodes != nullptr) nodes->push_back(id);
    }
    return values;
  }

  void run_observed(const float* input, float* output, int threads,
                    const std::function<void(const ObservedValue&)>& observe) {
    check_run_arguments(input, output, threads);
    if (options.precision != Precision::kFp32)
      throw std::logic_error("run_observed: calibration observes an fp32 network, this one is " +
                             std::string(precision_name(options.precision)));
    std::vector<int> nodes;
    quantizable_values(&nodes);
    std::map<int, int> index_of;
    for (std::size_t i = 0; i < nodes.size(); ++i) index_of[nodes[i]] = static_cast<int>(i);
    for (const Step& s : steps) {
      run_step(s, input, output, threads);
      const auto found = index_of.find(s.out);
      if (found == index_of.end() || (s.kind != NodeKind::kConv && s.kind != NodeKind::kConvTranspose)) continue;
      const Shape& shape = shapes[s.out];
      ObservedValue o;
      o.value = found->second;
      o.layout = graph.nodes[s.out].layout;
      o.channels = shape.channels;
      o.pixels = shape.height * shape.width;
      o.pixel_stride = s.out_stride;
      o.data = f32_pointer(s.out, input, output);
      observe(o);
    }
  }

  std::vector<StepProfile> profile(const float* input, float* output, int threads, int runs) {
    check_run_arguments(input, output, threads);
    if (runs < 1) throw std::invalid_argument("profile: runs must be at least 1, got " + std::to_string(runs));
    std::vector<std::vector<double>> times(steps.size());
    for (int r = 0; r < runs; ++r) {
      for (std::size_t i = 0; i < steps.size(); ++i) {
        const auto start = std::chrono::steady_clock::now();
        run_step(steps[i], input, output, threads);
        times[i].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      }
    }
    std::vector<StepProfile> result;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      std::sort(times[i].begin(), times[i].end());
      result.push_back({describe(steps[i]), step_macs(steps[i]), times[i][times[i].size() / 2]});
    }
    return result;
  }
};

Network Network::load(const std::string& path, const GraphOptions& options) {
  return from_weights(model_io::WeightFile::open(path), options);
}

Network Network::from_weights(model_io::WeightFile weights, const GraphOptions& options) {
  return Network(std::make_unique<Impl>(std::move(weights), options));
}

Network::Network(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Network::Network(Network&&) noexcept = default;
Network& Network::operator=(Network&&) noexcept = default;
Network::~Network() = default;

void Network::prepare(std::int64_t height, std::int64_t width, int max_threads) {
  impl_->prepare(height, width, max_threads);
}
void Network::run(const float* input, float* output, int threads) { impl_->run(input, output, threads); }
const model_io::ModelConfig& Network::config() const { return impl_->weights.config(); }
std::int64_t Network::input_channels() const { return impl_->graph.input_channels; }
std::int64_t Network::output_channels() const { return impl_->weights.config().head_channels(); }
std::int64_t Network::height() const { return impl_->height; }
std::int64_t Network::width() const { return impl_->width; }
MemoryReport Network::memory() const { return impl_->report; }
std::int64_t Network::macs() const { return impl_->macs; }

std::vector<ConvolutionStep> Network::convolution_steps() const {
  std::vector<ConvolutionStep> result;
  for (const Step& s : impl_->steps) {
    if (s.kind != NodeKind::kConv && s.kind != NodeKind::kConvTranspose) continue;
    const Node& node = impl_->graph.nodes[s.node];
    result.push_back({node.name, s.layer, s.residual >= 0, node.relu, node.implementation});
  }
  return result;
}

std::vector<StepProfile> Network::profile(const float* input, float* output, int threads, int runs) {
  return impl_->profile(input, output, threads, runs);
}

std::vector<QuantizableValue> Network::quantizable_values() const { return impl_->quantizable_values(); }

void Network::run_observed(const float* input, float* output, int threads,
                           const std::function<void(const ObservedValue&)>& observe) {
  impl_->run_observed(input, output, threads, observe);
}

std::vector<std::string> Network::describe_steps() const {
  std::vector<std::string> lines;
  for (const Step& s : impl_->steps) lines.push_back(impl_->describe(s));
  return lines;
}

}  // namespace lasernet::engine
