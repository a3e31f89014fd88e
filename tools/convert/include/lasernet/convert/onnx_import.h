#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/model_io/graph_spec.h"

namespace lasernet::convert {

// An ONNX model as the engine will run it: the layers of its graph and the float32 parameters they
// read, named by the ONNX initializers (or Constant outputs) they came from.
struct ImportedParameter {
  std::string name;
  std::vector<std::int64_t> shape;
  std::vector<float> values;
};

struct OnnxImport {
  model_io::GraphSpec graph;
  std::vector<ImportedParameter> parameters;
  std::int64_t input_channels = 0;
  // The input's height and width as the model declares them; 0 where an axis is symbolic (an
  // export with dynamic_axes).
  std::int64_t input_height = 0, input_width = 0;
  std::int64_t opset = 0;
  std::string producer;  // "pytorch 1.13.1"
};

// Limits on what the reader takes (docs/limits.md), far above any LaserNet export (the full
// 64x512 one has 226 nodes and 40 MB of weights).
inline constexpr std::size_t kMaxOnnxNodes = 1 << 16;
inline constexpr std::size_t kMaxOnnxInitializers = 1 << 16;
inline constexpr std::int64_t kMaxOnnxTensorElements = std::int64_t{1} << 30;

// Whether this build reads ONNX (libonnx-dev was found when it was configured).
bool onnx_import_available();

// Parses the ModelProto with libonnx's protobuf classes and maps its graph onto engine layers
// (docs/weight-format.md, "Imported graphs"): Conv, ConvTranspose, BatchNormalization, Relu, Add,
// Concat, Identity, and Slice over height and width (a crop), with the Constant, Shape, Gather,
// Unsqueeze, Squeeze, Concat and Cast chains that exporters leave in front of a Slice evaluated
// here. Layers the output does not depend on are dropped. Tensors stored as external data are
// read from files inside `external_data_folder`; with an empty folder they are refused. Anything
// else (an unsupported op or attribute, an initializer whose bytes disagree with its shape, an
// external path leaving the folder) throws FormatError naming `source`, the node, its op and inputs
// or the tensor.
OnnxImport import_onnx(const std::uint8_t* bytes, std::size_t size, const std::string& source,
                       const std::string& external_data_folder);
// The file at `path`; external data is looked up in its folder.
OnnxImport read_onnx(const std::string& path);

}  // namespace lasernet::convert
