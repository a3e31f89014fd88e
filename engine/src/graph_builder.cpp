#include "graph_builder.h"

#include <unordered_map>

namespace lasernet::engine {
namespace {

NodeKind node_kind(model_io::LayerOp op) {
  switch (op) {
    case model_io::LayerOp::kConv:
      return NodeKind::kConv;
    case model_io::LayerOp::kConvTranspose:
      return NodeKind::kConvTranspose;
    case model_io::LayerOp::kBatchNorm:
      return NodeKind::kBatchNorm;
    case model_io::LayerOp::kRelu:
      return NodeKind::kRelu;
    case model_io::LayerOp::kAdd:
      return NodeKind::kAdd;
    case model_io::LayerOp::kConcat:
      return NodeKind::kConcat;
    case model_io::LayerOp::kCrop:
      return NodeKind::kCrop;
  }
  return NodeKind::kRelu;
}

}  // namespace

Graph build_graph(const model_io::GraphSpec& spec, const model_io::WeightFile& weights) {
  Graph g;
  g.input_channels = weights.config().input_channels;
  Node input;
  input.kind = NodeKind::kInput;
  input.name = spec.input;
  g.input = g.add(std::move(input));
  std::unordered_map<std::string, int> values = {{spec.input, g.input}};
  for (const model_io::LayerSpec& l : spec.layers) {
    Node n;
    n.kind = node_kind(l.op);
    n.name = l.name;
    for (const std::string& in : l.inputs) n.inputs.push_back(values.at(in));
    switch (l.op) {
      case model_io::LayerOp::kConv:
      case model_io::LayerOp::kConvTranspose:
        n.window.in_channels = l.in_channels;
        n.window.out_channels = l.out_channels;
        n.window.kernel_h = l.kernel_h;
        n.window.kernel_w = l.kernel_w;
        n.window.stride_h = l.stride_h;
        n.window.stride_w = l.stride_w;
        n.window.pad_h = l.pad_h;
        n.window.pad_w = l.pad_w;
        n.window.output_pad_h = l.output_pad_h;
        n.window.output_pad_w = l.output_pad_w;
        n.weight = weights.tensor(l.weight).data;
        if (!l.bias.empty()) n.bias = weights.tensor(l.bias).data;
        break;
      case model_io::LayerOp::kBatchNorm:
        n.gamma = weights.tensor(l.gamma).data;
        n.beta = weights.tensor(l.beta).data;
        n.mean = weights.tensor(l.mean).data;
        n.var = weights.tensor(l.var).data;
        n.eps = static_cast<float>(l.eps);
        break;
      case model_io::LayerOp::kCrop: {
        const model_io::CropExtent* extents[2] = {&l.height, &l.width};
        for (int axis = 0; axis < 2; ++axis) {
          n.crop[axis].limit = extents[axis]->limit;
          if (extents[axis]->like.empty()) continue;
          n.crop[axis].like_input = static_cast<int>(n.inputs.size());
          n.inputs.push_back(values.at(extents[axis]->like));
        }
        break;
      }
      default:
        break;
    }
    values[l.name] = g.add(std::move(n));
  }
  g.output = values.at(spec.output);
  return g;
}

}  // namespace lasernet::engine
