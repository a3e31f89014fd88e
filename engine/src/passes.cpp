#include "passes.h"

#include <algorithm>
#include <cstring>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include "lasernet/kernels/batch_norm.h"

namespace lasernet::engine {
namespace {

bool is_conv(const Node& n) { return n.kind == NodeKind::kConv || n.kind == NodeKind::kConvTranspose; }

float* own(Graph& g, const float* source, std::size_t count) {
  g.owned.push_back(std::make_unique<kernels::AlignedBuffer>(count));
  float* p = g.owned.back()->data();
  if (source != nullptr && count > 0) std::memcpy(p, source, sizeof(float) * count);
  return p;
}

// Frees the owned buffers (folded weights that were packed) no node points at any more.
void release_unreferenced(Graph& g) {
  std::vector<const float*> referenced;
  for (const Node& node : g.nodes)
    for (const float* p : {node.weight, node.bias, node.packed, node.gamma, node.beta, node.mean, node.var, node.scales,
                           node.quantization.input, node.quantization.residual, node.quantization.output})
      if (p != nullptr) referenced.push_back(p);
  std::sort(referenced.begin(), referenced.end(), std::less<const float*>());
  g.owned.erase(std::remove_if(g.owned.begin(), g.owned.end(),
                               [&](const std::unique_ptr<kernels::AlignedBuffer>& buffer) {
                                 return !std::binary_search(referenced.begin(), referenced.end(),
                                                            static_cast<const float*>(buffer->data()),
                                                            std::less<const float*>());
                               }),
                g.owned.end());
}

// The layer a convolution node computes, at the size of a 1-sample input not yet known.
kernels::ConvLayer layer_of(const Node& node) {
  kernels::ConvLayer layer;
  layer.transposed = node.kind == NodeKind::kConvTranspose;
  layer.window = node.window;
  return layer;
}

// Gives `node` the first implementation of `activations` and `layout` that takes `layer` (its
// quantization included), and packs its weights and bias once for it; the packed copy is all a
// step reads, so the folded weights it came from are let go.
const kernels::ConvImplementation& choose_and_pack(Graph& g, Node& node, const kernels::ConvLayer& layer,
                                                   kernels::DType activations, const kernels::Layout* layout) {
  const kernels::ConvImplementation* chosen = nullptr;
  try {
    chosen = &kernels::choose_conv_implementation(layer, activations, layout);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(node.name + ": " + e.what());
  }
  float* packed = own(g, nullptr, chosen->packed_floats(layer));
  chosen->pack(layer, node.weight, node.bias, packed);
  node.implementation = chosen;
  node.packed = packed;
  node.layout = chosen->layout;
  node.quantization = layer.quantization;
  node.weight = node.bias = nullptr;
  return *chosen;
}

}  // namespace

int fold_batch_norms(Graph& g) {
  int folded = 0;
  const std::vector<std::vector<int>> users = g.users();
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    Node& bn = g.nodes[i];
    if (bn.removed || bn.kind != NodeKind::kBatchNorm) continue;
    const int producer = bn.inputs[0];
    Node& conv = g.nodes[producer];
    if (!is_conv(conv) || users[producer].size() != 1 || conv.relu || conv.residual >= 0 || producer == g.output)
      continue;
    const kernels::ConvWindow& w = conv.window;
    const std::int64_t weight_count = w.in_channels * w.out_channels * w.kernel_h * w.kernel_w;
    float* weight = own(g, conv.weight, static_cast<std::size_t>(weight_count));
    float* bias = own(g, conv.bias, static_cast<std::size_t>(w.out_channels));
    kernels::BatchNormParams params{bn.gamma, bn.beta, bn.mean, bn.var, w.out_channels, bn.eps};
    if (conv.kind == NodeKind::kConv)
      kernels::fold_batch_norm(params, weight, 1, w.in_channels * w.kernel_h * w.kernel_w, bias);
    else
      kernels::fold_batch_norm(params, weight, w.in_channels, w.kernel_h * w.kernel_w, bias);
    conv.weight = weight;
    conv.bias = bias;
    conv.name += "+" + bn.name;
    bn.removed = true;
    g.replace_uses(static_cast<int>(i), producer);
    ++folded;
  }
  return folded;
}

int fuse_epilogues(Graph& g) {
  int removed = 0;
  // Adds first, so conv -> add -> ReLU ends as one conv with residual and ReLU.
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    Node& add = g.nodes[i];
    if (add.removed || add.kind != NodeKind::kAdd) continue;
    const std::vector<std::vector<int>> users = g.users();
    for (int side = 0; side < 2; ++side) {
      const int producer = add.inputs[side];
      const int other = add.inputs[1 - side];
      Node& conv = g.nodes[producer];
      // The transposed-convolution kernel has no residual input.
      if (conv.kind != NodeKind::kConv || users[producer].size() != 1 || conv.relu || conv.residual >= 0 ||
          producer == g.output || other == producer)
        continue;
      conv.residual = other;
      conv.name += "+add";
      add.removed = true;
      g.replace_uses(static_cast<int>(i), producer);
      ++removed;
      break;
    }
  }
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    Node& relu = g.nodes[i];
    if (relu.removed || relu.kind != NodeKind::kRelu) continue;
    const std::vector<std::vector<int>> users = g.users();
    const int producer = relu.inputs[0];
    Node& conv = g.nodes[producer];
    if (!is_conv(conv) || users[producer].size() != 1 || conv.relu || producer == g.output) continue;
    conv.relu = true;
    conv.name += "+relu";
    relu.removed = true;
    g.replace_uses(static_cast<int>(i), producer);
    ++removed;
  }
  return removed;
}

int plan_convolutions(Graph& g, kernels::DType activations, const kernels::Layout* layout) {
  int planned = 0;
  for (Node& node : g.nodes) {
    if (node.removed || !is_conv(node)) continue;
    // A convolution over the raw range image stays fp32 (as in the int8 plan): bf16's 8 significant
    // bits round a 50 m range by up to 12 cm, an error that every later layer carries into the
    // boxes (docs/performance.md, "Figures behind choices in the code").
    const bool reads_input = g.nodes[node.inputs[0]].kind == NodeKind::kInput;
    const kernels::ConvImplementation& chosen =
        choose_and_pack(g, node, layer_of(node), reads_input ? kernels::DType::kF32 : activations, layout);
    node.dtype = &node == &g.nodes[g.output] ? kernels::DType::kF32 : chosen.activations;
    ++planned;
  }
  release_unreferenced(g);
  return planned;
}

std::vector<bool> never_negative_values(const Graph& g) {
  std::vector<bool> never_negative(g.nodes.size(), false);
  for (int id : g.execution_order()) {
    const Node& n = g.nodes[id];
    switch (n.kind) {
      case NodeKind::kConv:
      case NodeKind::kConvTranspose:
        never_negative[id] = n.relu;
        break;
      case NodeKind::kRelu:
        never_negative[id] = true;
        break;
      case NodeKind::kCrop:
      case NodeKind::kReorder:
        never_negative[id] = never_negative[n.inputs[0]];
        break;
      case NodeKind::kConcat: {
        bool all = true;
        for (int v : n.inputs) all = all && never_negative[v];
        never_negative[id] = all;
        break;
      }
      default:
        break;
    }
  }
  return never_negative;
}

int plan_int8_convolutions(Graph& g, const std::vector<model_io::ActivationScale>& scales,
                           const kernels::Layout* layout) {
  using kernels::DType;
  std::map<std::string, const model_io::ActivationScale*> records;
  for (const model_io::ActivationScale& a : scales) records[a.value] = &a;
  const std::vector<int> order = g.execution_order();
  const std::vector<bool> never_negative = never_negative_values(g);
  std::set<std::string> names;
  for (int id : order) names.insert(g.nodes[id].name);
  for (const model_io::ActivationScale& a : scales)
    if (!names.count(a.value))
      throw std::invalid_argument("activation scale '" + a.value +
                                  "' names no value of this model's graph (was it calibrated on another model, or "
                                  "with other graph rewrites?)");
  // The per-channel scales of value v: its record's (a single one spread over every channel), a
  // crop's or reorder's source's, or a concatenation's inputs' one after the other.
  std::map<int, const float*> known;
  const std::function<const float*(int)> scale_of = [&](int v) -> const float* {
    const auto done = known.find(v);
    if (done != known.end()) return done->second;
    const Node& n = g.nodes[v];
    const std::int64_t channels = g.channels(v);
    const float* result = nullptr;
    if (n.kind == NodeKind::kCrop || n.kind == NodeKind::kReorder) {
      result = scale_of(n.inputs[0]);
    } else if (n.kind == NodeKind::kConcat) {
      std::vector<float> joined;
      for (int input : n.inputs) {
        const float* part = scale_of(input);
        joined.insert(joined.end(), part, part + g.channels(input));
      }
      result = own(g, joined.data(), joined.size());
    } else {
      const auto found = records.find(n.name);
      if (found == records.end())
        throw std::invalid_argument("value '" + n.name +
                                    "' has no activation scale: int8 needs the scales of every "
                                    "value an int8 convolution reads or writes (lasernet-quantize records them)");
      const model_io::ActivationScale& record = *found->second;
      if (record.type == model_io::QuantizedType::kU8 && !never_negative[v])
        throw std::invalid_argument("activation scale '" + n.name +
                                    "' is recorded as u8, but the value can be negative");
      const std::size_t count = record.scales.size();
      if (count != 1 && count != static_cast<std::size_t>(channels))
        throw std::invalid_argument("activation scale '" + n.name + "' has " + std::to_string(count) +
                                    " scales, the value has " + std::to_string(channels) + " channels (expected " +
                                    std::to_string(channels) + " or 1)");
      std::vector<float> spread(static_cast<std::size_t>(channels), record.scales[0]);
      if (count > 1) spread = record.scales;
      result = own(g, spread.data(), spread.size());
    }
    known[v] = result;
    return result;
  };
  int planned = 0;
  for (int id : order) {
    Node& node = g.nodes[id];
    if (!is_conv(node)) continue;
    kernels::ConvLayer layer = layer_of(node);
    const bool produces_output = id == g.output;
    // The head stays fp32, reading its u8 input dequantized: its regression outputs are the boxes
    // themselves, and quantizing its weights per output channel over folded input scales cost
    // pedestrian AP far beyond what the head's small share of the network's time buys back
    // (docs/performance.md, "Figures behind choices in the code").
    const bool int8 = never_negative[node.inputs[0]] && !produces_output;
    if (int8) {
      layer.quantization.input = scale_of(node.inputs[0]);
      if (node.residual >= 0) {
        layer.quantization.residual = scale_of(node.residual);
        node.residual_dtype = never_negative[node.residual] ? DType::kU8 : DType::kS8;
      }
      layer.quantization.output = scale_of(id);
    }
    choose_and_pack(g, node, layer, int8 ? DType::kU8 : DType::kF32, layout);
    if (!int8) {
      node.dtype = DType::kF32;
    } else {
      node.dtype = node.relu ? DType::kU8 : DType::kS8;
      node.scales = layer.quantization.output;
    }
    planned += int8 ? 1 : 0;
  }
  // A concatenation is written in place by its inputs' producers: its scales are theirs.
  for (int id : order)
    if (g.nodes[id].kind == NodeKind::kConcat && never_negative[id]) g.nodes[id].scales = scale_of(id);
  release_unreferenced(g);
  return planned;
}

int assign_layouts(Graph& g) {
  using kernels::DType;
  using kernels::Layout;
  const std::vector<int> order = g.execution_order();
  std::map<std::tuple<int, Layout, DType, const float*>, int> reorders;
  // `value` as a reader needs it: of `layout` and `dtype`, and for u8 or s8 of per-channel `scales`.
  const auto convert = [&](int value, Layout layout, DType dtype, const float* scales) {
    if (!kernels::dtype_quantized(dtype)) scales = nullptr;
    const Node& from = g.nodes[value];
    const std::size_t scale_bytes = static_cast<std::size_t>(g.channels(value)) * sizeof(float);
    const bool same_scales =
        scales == nullptr || (from.scales != nullptr && std::memcmp(from.scales, scales, scale_bytes) == 0);
    if (from.layout == layout && from.dtype == dtype && same_scales) return value;
    const auto key = std::make_tuple(value, layout, dtype, scales);
    const auto found = reorders.find(key);
    if (found != reorders.end()) return found->second;
    Node reorder;
    reorder.kind = NodeKind::kReorder;
    reorder.name = from.name + ".to_" + kernels::layout_name(layout);
    if (dtype != from.dtype || kernels::dtype_quantized(dtype))
      reorder.name += std::string("_") + kernels::dtype_name(dtype);
    reorder.inputs = {value};
    reorder.layout = layout;
    reorder.dtype = dtype;
    reorder.scales = scales;
    const int id = g.add(std::move(reorder));
    reorders.emplace(key, id);
    return id;
  };
  for (int id : order) {
    const NodeKind kind = g.nodes[id].kind;
    if (kind == NodeKind::kInput) {
      g.nodes[id].layout = Layout::kNchw;
      g.nodes[id].dtype = DType::kF32;
      continue;
    }
    if (is_conv(g.nodes[id])) {
      Node& conv = g.nodes[id];
      const Layout layout = conv.implementation->layout;
      const DType reads = conv.implementation->activations;
      const int input = convert(conv.inputs[0], layout, reads, conv.quantization.input);
      g.nodes[id].inputs[0] = input;
      if (g.nodes[id].residual >= 0) {
        Node& c = g.nodes[id];
        const DType residual_type = kernels::dtype_quantized(reads) ? c.residual_dtype : reads;
        const int residual = convert(c.residual, layout, residual_type, c.quantization.residual);
        g.nodes[id].residual = residual;
        g.nodes[id].residual_dtype = residual_type;
      }
      continue;
    }
    const int first = g.nodes[id].inputs[0];
    const Layout layout = g.nodes[first].layout;
    const bool moves_data_only = kind == NodeKind::kConcat || kind == NodeKind::kCrop;
    const DType dtype = moves_data_only ? g.nodes[first].dtype : DType::kF32;
    // A concatenation's inputs take their slices of its scales (plan_int8_convolutions set
    // them); a crop keeps its source's.
    const bool quantized = kernels::dtype_quantized(dtype);
    const float* scales = nullptr;
    if (quantized) scales = kind == NodeKind::kConcat ? g.nodes[id].scales : g.nodes[first].scales;
    const std::size_t converted_from = kind == NodeKind::kConcat && quantized ? 0 : moves_data_only ? 1 : 0;
    // A crop's second input gives only its size.
    const std::size_t inputs = kind == NodeKind::kCrop ? 1 : g.nodes[id].inputs.size();
    std::int64_t channel = 0;
    for (std::size_t k = 0; k < inputs; ++k) {
      const int source = g.nodes[id].inputs[k];
      const std::int64_t source_channels = g.channels(source);
      if (k >= converted_from) {
        const int input = convert(source, layout, dtype, scales != nullptr ? scales + channel : nullptr);
        g.nodes[id].inputs[k] = input;
      }
      channel += source_channels;
    }
    g.nodes[id].layout = layout;
    g.nodes[id].dtype = dtype;
    g.nodes[id].scales = scales;
  }
  g.output = convert(g.output, Layout::kNchw, DType::kF32, nullptr);
  return static_cast<int>(reorders.size());
}

}  // namespace lasernet::engine
