#include "passes.h"

#include <algorithm>
#include <cstring>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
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

int plan_convolutions(Graph& g, const kernels::Layout* layout) {
  int planned = 0;
  for (Node& node : g.nodes) {
    if (node.removed || !is_conv(node)) continue;
    kernels::ConvLayer layer;
    layer.transposed = node.kind == NodeKind::kConvTranspose;
    layer.window = node.window;
    const kernels::ConvImplementation* chosen = nullptr;
    try {
      chosen = &kernels::choose_conv_implementation(layer, layout);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(node.name + ": " + e.what());
    }
    float* packed = own(g, nullptr, chosen->packed_floats(layer));
    chosen->pack(layer, node.weight, node.bias, packed);
    node.implementation = chosen;
    node.packed = packed;
    node.layout = chosen->layout;
    // The packed copy is all a step reads: the folded weights it came from can go.
    node.weight = node.bias = nullptr;
    ++planned;
  }
  std::vector<const float*> referenced;
  for (const Node& node : g.nodes)
    for (const float* p : {node.weight, node.bias, node.packed, node.gamma, node.beta, node.mean, node.var})
      if (p != nullptr) referenced.push_back(p);
  std::sort(referenced.begin(), referenced.end(), std::less<const float*>());
  g.owned.erase(std::remove_if(g.owned.begin(), g.owned.end(),
                               [&](const std::unique_ptr<kernels::AlignedBuffer>& buffer) {
                                 return !std::binary_search(referenced.begin(), referenced.end(),
                                                            static_cast<const float*>(buffer->data()),
                                                            std::less<const float*>());
                               }),
                g.owned.end());
  return planned;
}

int assign_layouts(Graph& g) {
  const std::vector<int> order = g.execution_order();
  std::map<std::pair<int, kernels::Layout>, int> reorders;
  const auto in_layout = [&](int value, kernels::Layout layout) {
    if (g.nodes[value].layout == layout) return value;
    const auto key = std::make_pair(value, layout);
    const auto found = reorders.find(key);
    if (found != reorders.end()) return found->second;
    Node reorder;
    reorder.kind = NodeKind::kReorder;
    reorder.name = g.nodes[value].name + ".to_" + kernels::layout_name(layout);
    reorder.inputs = {value};
    reorder.layout = layout;
    const int id = g.add(std::move(reorder));
    reorders.emplace(key, id);
    return id;
  };
  for (int id : order) {
    const NodeKind kind = g.nodes[id].kind;
    if (kind == NodeKind::kInput) {
      g.nodes[id].layout = kernels::Layout::kNchw;
      continue;
    }
    kernels::Layout layout = g.nodes[g.nodes[id].inputs[0]].layout;
    if (is_conv(g.nodes[id])) {
      layout = g.nodes[id].layout;
      const int input = in_layout(g.nodes[id].inputs[0], layout);
      g.nodes[id].inputs[0] = input;
      if (g.nodes[id].residual >= 0) {
        const int residual = in_layout(g.nodes[id].residual, layout);
        g.nodes[id].residual = residual;
      }
    } else if (kind == NodeKind::kAdd || kind == NodeKind::kConcat) {
      for (std::size_t k = 1; k < g.nodes[id].inputs.size(); ++k) {
        const int input = in_layout(g.nodes[id].inputs[k], layout);
        g.nodes[id].inputs[k] = input;
      }
    }
    g.nodes[id].layout = layout;
  }
  g.output = in_layout(g.output, kernels::Layout::kNchw);
  return static_cast<int>(reorders.size());
}

}  // namespace lasernet::engine
