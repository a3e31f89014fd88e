#include "graph_builder.h"

#include <map>

namespace lasernet::engine {
namespace {

class Builder {
 public:
  Builder(Graph& graph, const model_io::WeightFile& weights, float eps) : g_(graph), w_(weights), eps_(eps) {}

  // conv (or transposed conv), then its batch norm when the spec has one.
  int conv(const model_io::ConvSpec& spec, int input) {
    Node n;
    n.kind = spec.transposed ? NodeKind::kConvTranspose : NodeKind::kConv;
    n.name = spec.name;
    n.inputs = {input};
    n.window.in_channels = spec.in_channels;
    n.window.out_channels = spec.out_channels;
    n.window.kernel_h = spec.kernel_h;
    n.window.kernel_w = spec.kernel_w;
    n.window.stride_h = spec.stride_h;
    n.window.stride_w = spec.stride_w;
    n.window.pad_h = spec.pad_h;
    n.window.pad_w = spec.pad_w;
    n.window.output_pad_h = spec.output_pad_h;
    n.window.output_pad_w = spec.output_pad_w;
    n.weight = w_.tensor(spec.name + ".weight").data;
    if (spec.has_bias) n.bias = w_.tensor(spec.name + ".bias").data;
    int out = g_.add(std::move(n));
    if (spec.batch_norm.empty()) return out;
    Node bn;
    bn.kind = NodeKind::kBatchNorm;
    bn.name = spec.batch_norm;
    bn.inputs = {out};
    bn.gamma = w_.tensor(spec.batch_norm + ".weight").data;
    bn.beta = w_.tensor(spec.batch_norm + ".bias").data;
    bn.mean = w_.tensor(spec.batch_norm + ".running_mean").data;
    bn.var = w_.tensor(spec.batch_norm + ".running_var").data;
    bn.eps = eps_;
    return g_.add(std::move(bn));
  }

  int unary(NodeKind kind, const std::string& name, std::vector<int> inputs) {
    Node n;
    n.kind = kind;
    n.name = name;
    n.inputs = std::move(inputs);
    return g_.add(std::move(n));
  }

  int block(const model_io::ResidualBlockSpec& b, int input) {
    const std::string name = b.conv1.name.substr(0, b.conv1.name.rfind('.'));
    const int y = unary(NodeKind::kRelu, name + ".relu1", {conv(b.conv1, input)});
    const int z = conv(b.conv2, y);
    const int skip = b.projection ? conv(*b.projection, input) : input;
    return unary(NodeKind::kRelu, name + ".relu", {unary(NodeKind::kAdd, name + ".add", {z, skip})});
  }

 private:
  Graph& g_;
  const model_io::WeightFile& w_;
  float eps_;
};

}  // namespace

Graph build_graph(const model_io::NetworkSpec& spec, const model_io::WeightFile& weights) {
  Graph g;
  g.input_channels = spec.input_channels;
  Builder b(g, weights, static_cast<float>(spec.batch_norm_eps));
  Node input;
  input.kind = NodeKind::kInput;
  input.name = "input";
  g.input = g.add(std::move(input));
  std::map<std::string, int> outputs = {{"input", g.input}};
  for (const model_io::ModuleSpec& m : spec.modules) {
    int x = outputs.at(m.input);
    if (m.upsample) {
      const std::string prefix = m.upsample->name.substr(0, m.upsample->name.rfind('.'));
      const int up = b.unary(NodeKind::kRelu, prefix + ".up_relu", {b.conv(*m.upsample, outputs.at(m.coarse))});
      // An odd fine width has no exact multiple: the up-sampled map is cropped to the fine one.
      const int cropped = b.unary(NodeKind::kCrop, prefix + ".crop", {up, x});
      x = b.unary(NodeKind::kConcat, prefix + ".concat", {x, cropped});
    }
    for (const model_io::ResidualBlockSpec& block : m.blocks) x = b.block(block, x);
    outputs[m.name] = x;
  }
  g.output = b.conv(spec.head, outputs.at(spec.modules.back().name));
  return g;
}

}  // namespace lasernet::engine
