#include "graph.h"

#include <algorithm>
#include <queue>
#include <stdexcept>

namespace lasernet::engine {

const char* node_kind_name(NodeKind kind) {
  switch (kind) {
    case NodeKind::kInput:
      return "input";
    case NodeKind::kConv:
      return "conv";
    case NodeKind::kConvTranspose:
      return "conv_transpose";
    case NodeKind::kBatchNorm:
      return "batch_norm";
    case NodeKind::kRelu:
      return "relu";
    case NodeKind::kAdd:
      return "add";
    case NodeKind::kConcat:
      return "concat";
    case NodeKind::kCrop:
      return "crop";
    case NodeKind::kReorder:
      return "reorder";
  }
  return "?";
}

std::vector<std::vector<int>> Graph::users() const {
  std::vector<std::vector<int>> users(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].removed) continue;
    for (int in : nodes[i].inputs) users[in].push_back(static_cast<int>(i));
    if (nodes[i].residual >= 0) users[nodes[i].residual].push_back(static_cast<int>(i));
  }
  return users;
}

void Graph::replace_uses(int from, int to) {
  for (Node& n : nodes) {
    if (n.removed) continue;
    for (int& in : n.inputs)
      if (in == from) in = to;
    if (n.residual == from) n.residual = to;
  }
  if (output == from) output = to;
}

std::vector<int> Graph::execution_order() const {
  const std::vector<std::vector<int>> readers = users();
  std::vector<int> pending(nodes.size(), 0);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].removed) continue;
    pending[i] = static_cast<int>(nodes[i].inputs.size()) + (nodes[i].residual >= 0 ? 1 : 0);
  }
  std::priority_queue<int, std::vector<int>, std::greater<int>> ready;
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (!nodes[i].removed && pending[i] == 0) ready.push(static_cast<int>(i));
  std::vector<int> order;
  while (!ready.empty()) {
    const int n = ready.top();
    ready.pop();
    order.push_back(n);
    for (int reader : readers[n])
      if (--pending[reader] == 0) ready.push(reader);
  }
  std::size_t live = 0;
  for (const Node& n : nodes) live += n.removed ? 0 : 1;
  if (order.size() != live) throw std::logic_error("engine graph has a cycle");
  return order;
}

std::vector<Shape> infer_shapes(const Graph& graph, std::int64_t height, std::int64_t width) {
  std::vector<Shape> shapes(graph.nodes.size());
  for (int id : graph.execution_order()) {
    const Node& n = graph.nodes[id];
    auto in = [&](std::size_t k) { return shapes[n.inputs[k]]; };
    Shape s;
    switch (n.kind) {
      case NodeKind::kInput:
        s = {graph.input_channels, height, width};
        break;
      case NodeKind::kConv:
      case NodeKind::kConvTranspose: {
        kernels::ConvTranspose2dShape w = n.window;
        w.in_h = in(0).height;
        w.in_w = in(0).width;
        if (in(0).channels != w.in_channels)
          throw std::invalid_argument(n.name + ": input has " + std::to_string(in(0).channels) +
                                      " channels, expected " + std::to_string(w.in_channels));
        if (n.kind == NodeKind::kConv) {
          kernels::Conv2dShape c;
          static_cast<kernels::ConvWindow&>(c) = w;
          kernels::validate_conv2d_shape(c);
          s = {w.out_channels, c.out_h(), c.out_w()};
        } else {
          kernels::validate_conv_transpose2d_shape(w);
          s = {w.out_channels, w.out_h(), w.out_w()};
        }
        if (s.height < 1 || s.width < 1)
          throw std::invalid_argument(n.name + ": a " + std::to_string(w.in_h) + "x" + std::to_string(w.in_w) +
                                      " input leaves no output");
        break;
      }
      case NodeKind::kBatchNorm:
      case NodeKind::kRelu:
      case NodeKind::kReorder:
        s = in(0);
        break;
      case NodeKind::kAdd:
        s = in(0);
        if (in(1).channels != s.channels || in(1).height != s.height || in(1).width != s.width)
          throw std::invalid_argument(n.name + ": adds values of different shapes");
        break;
      case NodeKind::kConcat:
        s = in(0);
        s.channels = 0;
        for (int v : n.inputs) {
          if (shapes[v].height != s.height || shapes[v].width != s.width)
            throw std::invalid_argument(n.name + ": concatenates maps of different sizes");
          s.channels += shapes[v].channels;
        }
        break;
      case NodeKind::kCrop: {
        const std::int64_t source[2] = {in(0).height, in(0).width};
        std::int64_t kept[2];
        for (int axis = 0; axis < 2; ++axis) {
          const Node::CropExtent& e = n.crop[axis];
          if (e.like_input < 0) {
            kept[axis] = std::min(e.limit, source[axis]);
            continue;
          }
          const Shape& like = in(static_cast<std::size_t>(e.like_input));
          kept[axis] = axis == 0 ? like.height : like.width;
          if (kept[axis] > source[axis])
            throw std::invalid_argument(n.name + ": cannot crop a " + std::to_string(in(0).height) + "x" +
                                        std::to_string(in(0).width) + " map to the " +
                                        (axis == 0 ? "height " : "width ") + std::to_string(kept[axis]) + " of " +
                                        graph.nodes[n.inputs[e.like_input]].name);
        }
        s = {in(0).channels, kept[0], kept[1]};
        if (s.height < 1 || s.width < 1)
          throw std::invalid_argument(n.name + ": crops a " + std::to_string(in(0).height) + "x" +
                                      std::to_string(in(0).width) + " map to nothing");
        break;
      }
    }
    shapes[id] = s;
  }
  return shapes;
}

std::int64_t Graph::channels(int v) const {
  const Node& n = nodes[v];
  switch (n.kind) {
    case NodeKind::kInput:
      return input_channels;
    case NodeKind::kConv:
    case NodeKind::kConvTranspose:
      return n.window.out_channels;
    case NodeKind::kConcat: {
      std::int64_t sum = 0;
      for (int input : n.inputs) sum += channels(input);
      return sum;
    }
    default:
      return channels(n.inputs[0]);
  }
}

}  // namespace lasernet::engine
