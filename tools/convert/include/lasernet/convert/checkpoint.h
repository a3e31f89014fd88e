#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace lasernet::convert {

// One named tensor of a checkpoint, converted to contiguous float32 when it is floating point.
struct CheckpointTensor {
  std::string name;
  std::vector<std::int64_t> shape;
  std::string dtype;  // as stored: "float32", "float16", "int64", ...
  bool floating = false;
  std::vector<float> values;  // empty unless floating
};

struct Checkpoint {
  std::string format;  // "torch" or "safetensors"
  std::vector<CheckpointTensor> tensors;
  std::optional<std::string> config_json;       // a configuration the trainer stored with the weights
  std::vector<std::string> non_tensor_entries;  // state-dict keys whose value is not a tensor
};

struct CheckpointOptions {
  // The top-level entry holding the state dict; empty tries kStateDictKeys in order, then the
  // top level itself (a bare state dict).
  std::string state_dict_key;
};

inline constexpr const char* kStateDictKeys[] = {"state_dict", "model", "model_state_dict", "net"};

// torch.save's zip archive: a bare state_dict or one under one of kStateDictKeys (or the key the
// options name); a "config" entry beside it, a JSON string or a dict of plain values, is taken as
// the model configuration. The pickle runs in the restricted reader, so a malicious file is
// refused, never executed. Throws FormatError.
Checkpoint read_torch_checkpoint(const std::uint8_t* bytes, std::size_t size, const std::string& source,
                                 const CheckpointOptions& options = {});
// safetensors: JSON header + little-endian data; "__metadata__"."lasernet_config" is the config.
Checkpoint read_safetensors(const std::uint8_t* bytes, std::size_t size, const std::string& source);
// Picks the reader from the file's first bytes.
Checkpoint read_checkpoint(const std::string& path, const CheckpointOptions& options = {});

}  // namespace lasernet::convert
