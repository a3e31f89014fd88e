#include "lasernet/model_io/model_config.h"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "lasernet/model_io/config_keys.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {
namespace {

using nlohmann::json;

constexpr const char* kModuleNames[6] = {"1a", "2a", "3a", "1b", "2b", "1c"};
// Far above any real LaserNet; keeps shape arithmetic far from overflow on hostile input.
constexpr std::int64_t kMaxBlocks = 1024;

class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw FormatError(source_ + ": model config field '" + field + "' " + problem);
  }

  const json& member(const json& object, const std::string& path, const char* key) const {
    const std::string field = path.empty() ? key : path + "." + key;
    if (!object.is_object()) fail(path, "must be an object, found " + std::string(object.type_name()));
    const auto it = object.find(key);
    if (it == object.end()) fail(field, "is missing");
    return *it;
  }

  std::int64_t integer(const json& value, const std::string& field, std::int64_t low, std::int64_t high) const {
    if (!value.is_number_integer()) fail(field, "must be an integer, found " + value.dump());
    const std::int64_t v = value.get<std::int64_t>();
    if (v < low || v > high)
      fail(field, "must be in [" + std::to_string(low) + ", " + std::to_string(high) + "], found " + std::to_string(v));
    return v;
  }

  // Refuses any key of `object` not in `known` (docs/model-config.md: every object is read strictly).
  void only(const json& object, const std::string& path, const std::vector<std::string>& known) const {
    for (const auto& [key, value] : object.items())
      if (std::find(known.begin(), known.end(), key) == known.end())
        fail(path.empty() ? key : path + "." + key, unknown_field_problem(key, known));
  }

  std::string text(const json& value, const std::string& field) const {
    if (!value.is_string() || value.get<std::string>().empty() || value.get<std::string>().size() > kMaxNameBytes)
      fail(field,
           "must be a name of 1 to " + std::to_string(kMaxNameBytes) + " bytes, found " + value.dump().substr(0, 80));
    return value.get<std::string>();
  }

  std::array<std::int64_t, 2> pair(const json& value, const std::string& field, std::int64_t low,
                                   std::int64_t high) const {
    if (!value.is_array() || value.size() != 2) fail(field, "must be an array of 2 integers, found " + value.dump());
    return {integer(value[0], field + "[0]", low, high), integer(value[1], field + "[1]", low, high)};
  }

 private:
  std::string source_;
};

// A transposed convolution multiplies the size by the stride only if kernel >= stride and the
// output padding the rule needs stays below the stride (PyTorch's own constraint).
void check_upsample(const Reader& reader, std::int64_t kernel, std::int64_t stride, const std::string& field) {
  const std::int64_t excess = kernel - stride;
  if (excess < 0) reader.fail(field, "is smaller than the down-sampling stride " + std::to_string(stride));
  const std::int64_t output_pad = 2 * ((excess + 1) / 2) - excess;
  if (output_pad >= stride && output_pad > 0)
    reader.fail(field, "= " + std::to_string(kernel) + " cannot up-sample by stride " + std::to_string(stride) +
                           " exactly (kernel - stride must be even when the stride is 1)");
}

CropExtent crop_extent(const Reader& reader, const json& layer, const std::string& path, const char* key) {
  CropExtent extent;
  if (!layer.contains(key)) return extent;
  const json& value = layer[key];
  const std::string field = path + "." + key;
  if (value.is_object()) {
    reader.only(value, field, {"like"});
    extent.like = reader.text(reader.member(value, field, "like"), field + ".like");
  } else {
    extent.limit = reader.integer(value, field, 0, CropExtent::kWhole - 1);
  }
  return extent;
}

GraphSpec parse_graph(const Reader& reader, const json& section) {
  GraphSpec graph;
  graph.input = reader.text(reader.member(section, "graph", "input"), "graph.input");
  graph.output = reader.text(reader.member(section, "graph", "output"), "graph.output");
  reader.only(section, "graph", {"input", "output", "layers"});
  const json& layers = reader.member(section, "graph", "layers");
  if (!layers.is_array() || layers.empty() || static_cast<std::int64_t>(layers.size()) > kMaxGraphLayers)
    reader.fail("graph.layers",
                "must be an array of 1 to " + std::to_string(kMaxGraphLayers) + " layers, found " +
                    (layers.is_array() ? std::to_string(layers.size()) + " layers" : layers.type_name()));
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const json& j = layers[i];
    const std::string path = "graph.layers[" + std::to_string(i) + "]";
    LayerSpec l;
    const std::string op = reader.text(reader.member(j, path, "op"), path + ".op");
    l.name = reader.text(reader.member(j, path, "name"), path + ".name");
    const json& inputs = reader.member(j, path, "inputs");
    if (!inputs.is_array() || inputs.empty() || inputs.size() > 256)
      reader.fail(path + ".inputs", "must be an array of 1 to 256 value names, found " + inputs.dump().substr(0, 80));
    for (std::size_t k = 0; k < inputs.size(); ++k)
      l.inputs.push_back(reader.text(inputs[k], path + ".inputs[" + std::to_string(k) + "]"));
    std::vector<std::string> known = {"op", "name", "inputs"};
    if (op == "conv" || op == "conv_transpose") {
      l.op = op == "conv" ? LayerOp::kConv : LayerOp::kConvTranspose;
      const auto channels = reader.pair(reader.member(j, path, "channels"), path + ".channels", 1, kMaxChannels);
      l.in_channels = channels[0];
      l.out_channels = channels[1];
      const auto kernel = reader.pair(reader.member(j, path, "kernel"), path + ".kernel", 1, kMaxKernel);
      const auto stride = reader.pair(reader.member(j, path, "stride"), path + ".stride", 1, kMaxStride);
      const auto pad = reader.pair(reader.member(j, path, "pad"), path + ".pad", 0, kMaxKernel);
      std::tie(l.kernel_h, l.kernel_w) = std::pair(kernel[0], kernel[1]);
      std::tie(l.stride_h, l.stride_w) = std::pair(stride[0], stride[1]);
      std::tie(l.pad_h, l.pad_w) = std::pair(pad[0], pad[1]);
      l.weight = reader.text(reader.member(j, path, "weight"), path + ".weight");
      if (j.contains("bias")) l.bias = reader.text(j["bias"], path + ".bias");
      known.insert(known.end(), {"channels", "kernel", "stride", "pad", "weight", "bias"});
      if (l.op == LayerOp::kConvTranspose) {
        const auto output_pad = reader.pair(reader.member(j, path, "output_pad"), path + ".output_pad", 0, kMaxStride);
        std::tie(l.output_pad_h, l.output_pad_w) = std::pair(output_pad[0], output_pad[1]);
        known.push_back("output_pad");
      }
    } else if (op == "batch_norm") {
      l.op = LayerOp::kBatchNorm;
      l.out_channels = reader.integer(reader.member(j, path, "channels"), path + ".channels", 1, kMaxChannels);
      l.gamma = reader.text(reader.member(j, path, "scale"), path + ".scale");
      l.beta = reader.text(reader.member(j, path, "bias"), path + ".bias");
      l.mean = reader.text(reader.member(j, path, "mean"), path + ".mean");
      l.var = reader.text(reader.member(j, path, "var"), path + ".var");
      const json& eps = reader.member(j, path, "eps");
      if (!eps.is_number() || !(eps.get<double>() > 0.0) || !(eps.get<double>() < 1.0))
        reader.fail(path + ".eps", "must be a number in (0, 1), found " + eps.dump());
      l.eps = eps.get<double>();
      known.insert(known.end(), {"channels", "scale", "bias", "mean", "var", "eps"});
    } else if (op == "crop") {
      l.op = LayerOp::kCrop;
      l.height = crop_extent(reader, j, path, "height");
      l.width = crop_extent(reader, j, path, "width");
      known.insert(known.end(), {"height", "width"});
    } else if (op == "relu") {
      l.op = LayerOp::kRelu;
    } else if (op == "add") {
      l.op = LayerOp::kAdd;
    } else if (op == "concat") {
      l.op = LayerOp::kConcat;
    } else {
      reader.fail(path + ".op", "is '" + op +
                                    "', not a layer the engine runs (conv, conv_transpose, batch_norm, relu, "
                                    "add, concat, crop)");
    }
    reader.only(j, path, known);
    graph.layers.push_back(std::move(l));
  }
  return graph;
}

}  // namespace

const ModuleConfig& ModelConfig::module(const std::string& name) const {
  for (const ModuleConfig& m : modules)
    if (m.name == name) return m;
  throw std::out_of_range("no module named " + name);
}

std::int64_t ModelConfig::head_channels() const {
  std::int64_t total = static_cast<std::int64_t>(classes.size()) + 1;
  for (std::int64_t k : components) total += kValuesPerComponent * k;
  return total;
}

ModelConfig parse_model_config(const std::string& json_text, const std::string& source) {
  Reader reader(source);
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number like 1e605
    throw FormatError(source + ": model config is not valid JSON: " + e.what());
  }
  ModelConfig config;
  config.json = json_text;
  if (!root.is_object()) reader.fail("", "(the document) must be an object, found " + std::string(root.type_name()));
  reader.only(root, "",
              {"format", "version", "input", "modules", "graph", "downsample_stride", "upsample_kernel",
               "batch_norm_eps", "head", kProjectionSection, kPostprocessSection});
  if (root.contains("format") && root["format"] != "lasernet-config")
    reader.fail("format", "must be \"lasernet-config\", found " + root["format"].dump());
  if (root.contains("version")) reader.integer(root["version"], "version", 1, 1);

  const json& input = reader.member(root, "", "input");
  config.input_channels = reader.integer(reader.member(input, "input", "channels"), "input.channels", 1, kMaxChannels);
  config.input_height = reader.integer(reader.member(input, "input", "height"), "input.height", 1, kMaxInputHeight);
  config.input_width = reader.integer(reader.member(input, "input", "width"), "input.width", 1, kMaxInputWidth);
  reader.only(input, "input", {"channels", "height", "width"});

  if (root.contains("graph")) {
    for (const char* key : {"modules", "downsample_stride", "upsample_kernel", "batch_norm_eps"})
      if (root.contains(key))
        reader.fail(key,
                    "cannot stand beside a 'graph' section: the graph is the whole network (docs/model-config.md)");
    config.graph = parse_graph(reader, root["graph"]);
  } else {
    const json& modules = reader.member(root, "", "modules");
    for (int i = 0; i < 6; ++i) {
      const std::string path = std::string("modules.") + kModuleNames[i];
      const json& m = reader.member(modules, "modules", kModuleNames[i]);
      config.modules[i].name = kModuleNames[i];
      config.modules[i].width = reader.integer(reader.member(m, path, "width"), path + ".width", 1, kMaxChannels);
      config.modules[i].blocks = reader.integer(reader.member(m, path, "blocks"), path + ".blocks", 1, kMaxBlocks);
      reader.only(m, path, {"width", "blocks"});
    }
    for (const auto& [key, value] : modules.items()) {
      bool known = false;
      for (const char* name : kModuleNames) known = known || key == name;
      if (!known) reader.fail("modules." + key, "is not a LaserNet module (expected 1a, 2a, 3a, 1b, 2b, 1c)");
    }

    config.downsample_stride = reader.pair(reader.member(root, "", "downsample_stride"), "downsample_stride", 1, 4);
    config.upsample_kernel = reader.pair(reader.member(root, "", "upsample_kernel"), "upsample_kernel", 1, kMaxKernel);
    check_upsample(reader, config.upsample_kernel[0], config.downsample_stride[0], "upsample_kernel[0]");
    check_upsample(reader, config.upsample_kernel[1], config.downsample_stride[1], "upsample_kernel[1]");
    if (root.contains("batch_norm_eps")) {
      const json& eps = root["batch_norm_eps"];
      if (!eps.is_number() || !(eps.get<double>() > 0.0) || !(eps.get<double>() < 1.0))
        reader.fail("batch_norm_eps", "must be a number in (0, 1), found " + eps.dump());
      config.batch_norm_eps = eps.get<double>();
    }
  }

  const json& head = reader.member(root, "", "head");
  const json& classes = reader.member(head, "head", "classes");
  const json& components = reader.member(head, "head", "components");
  reader.only(head, "head", {"classes", "components"});
  if (!classes.is_array() || classes.empty() || classes.size() > 256)
    reader.fail("head.classes", "must be a non-empty array of at most 256 class names, found " + classes.dump());
  for (std::size_t i = 0; i < classes.size(); ++i) {
    if (!classes[i].is_string() || classes[i].get<std::string>().empty())
      reader.fail("head.classes[" + std::to_string(i) + "]", "must be a non-empty string, found " + classes[i].dump());
    for (const std::string& earlier : config.classes)
      if (earlier == classes[i].get<std::string>()) reader.fail("head.classes", "names " + earlier + " twice");
    config.classes.push_back(classes[i].get<std::string>());
  }
  if (!components.is_array() || components.size() != classes.size())
    reader.fail("head.components", "must be an array with one count per class (" + std::to_string(classes.size()) +
                                       "), found " + components.dump());
  for (std::size_t i = 0; i < components.size(); ++i)
    config.components.push_back(reader.integer(components[i], "head.components[" + std::to_string(i) + "]", 1, 64));
  if (config.graph) {
    const std::vector<std::int64_t> channels = check_graph(*config.graph, config.input_channels, source);
    for (std::size_t i = 0; i < channels.size(); ++i)
      if (config.graph->layers[i].name == config.graph->output && channels[i] != config.head_channels())
        reader.fail("graph.output", "'" + config.graph->output + "' has " + std::to_string(channels[i]) +
                                        " channels, the head's classes and components need " +
                                        std::to_string(config.head_channels()) +
                                        " (classes + 1, then 8 per component)");
  }
  return config;
}

ModelConfig load_model_config(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  return parse_model_config(std::string(bytes.begin(), bytes.end()), path);
}

}  // namespace lasernet::model_io
