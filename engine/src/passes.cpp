#include "passes.h"

#include <cstring>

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
    if (!is_conv(conv) || users[producer].size() != 1 || conv.relu || conv.residual >= 0 || producer == g.output) continue;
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

}  // namespace lasernet::engine
