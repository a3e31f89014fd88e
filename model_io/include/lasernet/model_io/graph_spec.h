#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace lasernet::model_io {

// The network as a list of layers over named values, which is what the engine builds its graph
// from. A configuration's `modules` imply one (network_spec.h, graph_spec); a configuration may
// instead carry one verbatim in its `graph` section, which is how a network imported from ONNX,
// whose topology `modules` cannot describe, travels in a weight file (docs/model-config.md).
enum class LayerOp { kConv, kConvTranspose, kBatchNorm, kRelu, kAdd, kConcat, kCrop };
const char* layer_op_name(LayerOp op);  // the `op` of the graph section: "conv", "batch_norm", ...

// How much of one axis a crop keeps, counted from 0: the whole extent, the extent of another value
// along the same axis, or at most `limit` (the end of an ONNX Slice, clamped to the extent as ONNX
// clamps it).
struct CropExtent {
  static constexpr std::int64_t kWhole = std::numeric_limits<std::int64_t>::max();
  std::string like;  // a value name, or empty
  std::int64_t limit = kWhole;
};

struct LayerSpec {
  LayerOp op = LayerOp::kRelu;
  std::string name;                 // the value the layer produces
  std::vector<std::string> inputs;  // values it reads, in order; kCrop: its source only

  // kConv, kConvTranspose. The weight is [out, in, kh, kw], a transposed one [in, out, kh, kw].
  std::int64_t in_channels = 0, out_channels = 0;
  std::int64_t kernel_h = 1, kernel_w = 1;
  std::int64_t stride_h = 1, stride_w = 1;
  std::int64_t pad_h = 0, pad_w = 0;
  std::int64_t output_pad_h = 0, output_pad_w = 0;
  std::string weight, bias;  // parameter names; no bias when empty

  // kBatchNorm: the four [channels] parameters and epsilon.
  std::string gamma, beta, mean, var;
  double eps = 1e-5;

  // kCrop
  CropExtent height, width;

  std::vector<std::int64_t> weight_shape() const;
};

struct GraphSpec {
  std::string input;  // the name of the network's input value
  std::string output;
  std::vector<LayerSpec> layers;  // each reads only the input and values of layers before it
};

struct ParameterSpec {
  std::string name;
  std::vector<std::int64_t> shape;
};

// Limits on a graph read from a file (docs/limits.md): far above any LaserNet (the full one has
// 150 layers), low enough that shape arithmetic stays far from overflow on hostile input.
inline constexpr std::int64_t kMaxGraphLayers = 1 << 14;
inline constexpr std::int64_t kMaxChannels = 1 << 16;
inline constexpr std::int64_t kMaxKernel = 16;
inline constexpr std::int64_t kMaxStride = 16;
// Value, layer and parameter names: the weight file's limit on a tensor name.
inline constexpr std::size_t kMaxNameBytes = 4096;

// "[64, 5, 3, 3]"
std::string shape_to_string(const std::vector<std::int64_t>& shape);

// Checks the graph as a whole and returns each layer's output channels: unique value names, inputs
// defined before they are read, channel counts that agree (a convolution's in_channels with its
// input, an add's two inputs, a batch norm with what it normalises), kernel, stride and padding
// within limits, a parameter named twice with two shapes, and the output naming a layer. Throws
// FormatError starting with `source` and naming the layer and field.
std::vector<std::int64_t> check_graph(const GraphSpec& graph, std::int64_t input_channels, const std::string& source);
// The graph as a configuration's `graph` section (a JSON object), which parse_model_config reads
// back to an equal GraphSpec.
std::string graph_section_json(const GraphSpec& graph);
// Every parameter the graph reads, once each, in the order the layers first read them.
std::vector<ParameterSpec> expected_parameters(const GraphSpec& graph);

}  // namespace lasernet::model_io
