#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lasernet/model_io/graph_spec.h"

namespace lasernet::model_io {

// One module of the Deep-Layer-Aggregation network: its output channels and residual blocks.
struct ModuleConfig {
  std::string name;  // 1a, 2a, 3a, 1b, 2b, 1c
  std::int64_t width = 0;
  std::int64_t blocks = 0;
};

// The network half of a LaserNet model configuration (docs/model-config.md). The head's class list
// and mixture components fix its channel count; what the channels mean is the detector's business.
struct ModelConfig {
  std::int64_t input_channels = 5;
  std::int64_t input_height = 64;  // the shape the model was trained at; the engine accepts others
  std::int64_t input_width = 512;
  // The network is either the LaserNet topology these three describe, or, when the configuration
  // has a `graph` section instead (an imported ONNX model), that graph; never both.
  std::array<ModuleConfig, 6> modules;  // in the order 1a, 2a, 3a, 1b, 2b, 1c
  std::array<std::int64_t, 2> downsample_stride{1, 2};
  std::array<std::int64_t, 2> upsample_kernel{1, 4};
  std::optional<GraphSpec> graph;
  double batch_norm_eps = 1e-5;
  std::vector<std::string> classes;
  std::vector<std::int64_t> components;  // mixture components per class
  std::string json;                      // the configuration as given, kept verbatim in weight files

  const ModuleConfig& module(const std::string& name) const;
  // Class logits (classes + background), then per class and component 8 values.
  std::int64_t head_channels() const;
};

inline constexpr std::int64_t kValuesPerComponent = 8;
// Range-image size limits (docs/limits.md): far above any spinning LiDAR (an HDL-64E is 64 x 2048
// at its finest, a 128-beam sensor 128 x 4096), and low enough that a typo of a few zeros is refused
// here instead of asking the engine for terabytes.
inline constexpr std::int64_t kMaxInputHeight = 1024;
inline constexpr std::int64_t kMaxInputWidth = 16384;
// The configuration's top-level sections that the detector reads (docs/detector-config.md); the
// network reader accepts them by name and leaves their contents to it.
inline constexpr const char* kProjectionSection = "projection";
inline constexpr const char* kPostprocessSection = "postprocess";

// Parses and validates a configuration; `source` (a file name) prefixes every error, which names
// the field and what was expected. Throws FormatError.
ModelConfig parse_model_config(const std::string& json_text, const std::string& source);
ModelConfig load_model_config(const std::string& path);

}  // namespace lasernet::model_io
