#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lasernet/model_io/graph_spec.h"
#include "lasernet/model_io/model_config.h"

namespace lasernet::model_io {

// The LaserNet layers a configuration's `modules` imply, with their canonical parameter names (the
// state_dict names of tools/reference/lasernet_model.py).
struct ConvSpec {
  std::string name;  // parameter prefix, e.g. "extract_2a.blocks.0.conv1"
  bool transposed = false;
  std::int64_t in_channels = 0, out_channels = 0;
  std::int64_t kernel_h = 1, kernel_w = 1;
  std::int64_t stride_h = 1, stride_w = 1;
  std::int64_t pad_h = 0, pad_w = 0;
  std::int64_t output_pad_h = 0, output_pad_w = 0;
  bool has_bias = false;
  std::string batch_norm;  // prefix of the batch norm that follows, or empty

  std::vector<std::int64_t> weight_shape() const;
};

// conv1-BN-ReLU-conv2-BN + skip (projected where the shape changes), then ReLU.
struct ResidualBlockSpec {
  ConvSpec conv1, conv2;
  std::optional<ConvSpec> projection;
};

struct ModuleSpec {
  std::string name;
  std::string input;                 // extraction: "input" or the previous module; aggregation: the fine input
  std::string coarse;                // aggregation only
  std::optional<ConvSpec> upsample;  // aggregation only: transposed conv + BN + ReLU
  std::vector<ResidualBlockSpec> blocks;
  std::int64_t width = 0;
};

struct NetworkSpec {
  std::int64_t input_channels = 0;
  std::vector<ModuleSpec> modules;  // in execution order
  ConvSpec head;
  double batch_norm_eps = 1e-5;
};

// Throws FormatError for a configuration with a `graph` section, which has no modules.
NetworkSpec network_spec(const ModelConfig& config);
// The graph of any configuration: its `graph` section, or the one its modules imply. The
// weight-file reader checks the tensors against it and the engine builds from it, so the two
// cannot disagree.
GraphSpec graph_spec(const ModelConfig& config);
// Bookkeeping buffers of a training framework that inference never reads (BatchNorm's
// num_batches_tracked); the converter skips them without calling them unused.
bool is_training_only_parameter(const std::string& name);

}  // namespace lasernet::model_io
