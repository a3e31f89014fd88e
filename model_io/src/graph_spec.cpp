#include "lasernet/model_io/graph_spec.h"

#include <map>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {
namespace {

std::vector<ParameterSpec> parameters_of(const LayerSpec& layer) {
  switch (layer.op) {
    case LayerOp::kConv:
    case LayerOp::kConvTranspose: {
      std::vector<ParameterSpec> p = {{layer.weight, layer.weight_shape()}};
      if (!layer.bias.empty()) p.push_back({layer.bias, {layer.out_channels}});
      return p;
    }
    case LayerOp::kBatchNorm:
      return {{layer.gamma, {layer.out_channels}},
              {layer.beta, {layer.out_channels}},
              {layer.mean, {layer.out_channels}},
              {layer.var, {layer.out_channels}}};
    default:
      return {};
  }
}

}  // namespace

std::string shape_to_string(const std::vector<std::int64_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

const char* layer_op_name(LayerOp op) {
  switch (op) {
    case LayerOp::kConv:
      return "conv";
    case LayerOp::kConvTranspose:
      return "conv_transpose";
    case LayerOp::kBatchNorm:
      return "batch_norm";
    case LayerOp::kRelu:
      return "relu";
    case LayerOp::kAdd:
      return "add";
    case LayerOp::kConcat:
      return "concat";
    case LayerOp::kCrop:
      return "crop";
  }
  return "?";
}

std::vector<std::int64_t> LayerSpec::weight_shape() const {
  if (op == LayerOp::kConvTranspose) return {in_channels, out_channels, kernel_h, kernel_w};
  return {out_channels, in_channels, kernel_h, kernel_w};
}

std::vector<std::int64_t> check_graph(const GraphSpec& graph, std::int64_t input_channels, const std::string& source) {
  auto fail = [&](std::size_t i, const std::string& problem) {
    const LayerSpec& l = graph.layers[i];
    throw FormatError(source + ": graph layer " + std::to_string(i) + " ('" + l.name + "', " + layer_op_name(l.op) +
                      ") " + problem);
  };
  if (graph.layers.empty()) throw FormatError(source + ": graph has no layers");
  if (static_cast<std::int64_t>(graph.layers.size()) > kMaxGraphLayers)
    throw FormatError(source + ": graph has " + std::to_string(graph.layers.size()) + " layers, more than the limit " +
                      std::to_string(kMaxGraphLayers));
  std::unordered_map<std::string, std::int64_t> channels = {{graph.input, input_channels}};
  std::vector<std::int64_t> produced;
  std::map<std::string, std::vector<std::int64_t>> parameter_shapes;
  for (std::size_t i = 0; i < graph.layers.size(); ++i) {
    const LayerSpec& l = graph.layers[i];
    std::vector<std::int64_t> in;
    for (const std::string& name : l.inputs) {
      const auto it = channels.find(name);
      if (it == channels.end()) fail(i, "reads '" + name + "', which no earlier layer produces");
      in.push_back(it->second);
    }
    const std::size_t arity = l.op == LayerOp::kAdd ? 2 : l.op == LayerOp::kConcat ? in.size() : 1;
    if (in.size() != arity || in.empty())
      fail(i, "has " + std::to_string(in.size()) + " inputs, expected " +
                  (l.op == LayerOp::kConcat ? std::string("at least 1") : std::to_string(arity)));
    std::int64_t out = in[0];
    switch (l.op) {
      case LayerOp::kConv:
      case LayerOp::kConvTranspose:
        if (l.in_channels != in[0])
          fail(i, "takes " + std::to_string(l.in_channels) + " channels, its input '" + l.inputs[0] + "' has " +
                      std::to_string(in[0]));
        if (l.op == LayerOp::kConvTranspose && (l.output_pad_h >= l.stride_h || l.output_pad_w >= l.stride_w))
          fail(i, "has an output padding not smaller than its stride");
        out = l.out_channels;
        break;
      case LayerOp::kBatchNorm:
        if (l.out_channels != in[0])
          fail(i, "normalises " + std::to_string(l.out_channels) + " channels, its input '" + l.inputs[0] + "' has " +
                      std::to_string(in[0]));
        break;
      case LayerOp::kAdd:
        if (in[0] != in[1])
          fail(i, "adds '" + l.inputs[0] + "' (" + std::to_string(in[0]) + " channels) to '" + l.inputs[1] + "' (" +
                      std::to_string(in[1]) + ")");
        break;
      case LayerOp::kConcat:
        out = 0;
        for (std::int64_t c : in) out += c;
        if (out > kMaxChannels)
          fail(i, "has " + std::to_string(out) + " channels, more than " + std::to_string(kMaxChannels));
        break;
      case LayerOp::kCrop:
        for (const std::string* like : {&l.height.like, &l.width.like})
          if (!like->empty() && !channels.count(*like))
            fail(i, "crops to the size of '" + *like + "', which no earlier layer produces");
        break;
      case LayerOp::kRelu:
        break;
    }
    for (const ParameterSpec& p : parameters_of(l)) {
      if (p.name.empty()) fail(i, "names no parameter for one of its tensors");
      const auto [it, inserted] = parameter_shapes.emplace(p.name, p.shape);
      if (!inserted && it->second != p.shape)
        fail(i, "reads parameter '" + p.name + "' as " + shape_to_string(p.shape) + ", an earlier layer as " +
                    shape_to_string(it->second));
    }
    if (!channels.emplace(l.name, out).second)
      fail(i, l.name == graph.input ? "has the name of the network's input" : "has the name of an earlier layer");
    produced.push_back(out);
  }
  bool output_found = false;
  for (const LayerSpec& l : graph.layers) output_found = output_found || l.name == graph.output;
  if (!output_found) throw FormatError(source + ": graph output '" + graph.output + "' is not a layer of the graph");
  return produced;
}

std::vector<ParameterSpec> expected_parameters(const GraphSpec& graph) {
  std::vector<ParameterSpec> params;
  std::map<std::string, bool> seen;
  for (const LayerSpec& layer : graph.layers)
    for (ParameterSpec& p : parameters_of(layer))
      if (seen.emplace(p.name, true).second) params.push_back(std::move(p));
  return params;
}

std::string graph_section_json(const GraphSpec& graph) {
  using nlohmann::json;
  auto pair = [](std::int64_t a, std::int64_t b) { return json::array({a, b}); };
  auto extent = [](const CropExtent& e) -> json {
    if (!e.like.empty()) return json{{"like", e.like}};
    return e.limit;
  };
  json layers = json::array();
  for (const LayerSpec& l : graph.layers) {
    json j = {{"op", layer_op_name(l.op)}, {"name", l.name}, {"inputs", l.inputs}};
    switch (l.op) {
      case LayerOp::kConv:
      case LayerOp::kConvTranspose:
        j["channels"] = pair(l.in_channels, l.out_channels);
        j["kernel"] = pair(l.kernel_h, l.kernel_w);
        j["stride"] = pair(l.stride_h, l.stride_w);
        j["pad"] = pair(l.pad_h, l.pad_w);
        if (l.op == LayerOp::kConvTranspose) j["output_pad"] = pair(l.output_pad_h, l.output_pad_w);
        j["weight"] = l.weight;
        if (!l.bias.empty()) j["bias"] = l.bias;
        break;
      case LayerOp::kBatchNorm:
        j["channels"] = l.out_channels;
        j["scale"] = l.gamma;
        j["bias"] = l.beta;
        j["mean"] = l.mean;
        j["var"] = l.var;
        j["eps"] = l.eps;
        break;
      case LayerOp::kCrop:
        if (!l.height.like.empty() || l.height.limit != CropExtent::kWhole) j["height"] = extent(l.height);
        if (!l.width.like.empty() || l.width.limit != CropExtent::kWhole) j["width"] = extent(l.width);
        break;
      default:
        break;
    }
    layers.push_back(std::move(j));
  }
  return json{{"input", graph.input}, {"output", graph.output}, {"layers", std::move(layers)}}.dump();
}

}  // namespace lasernet::model_io
