#pragma once

#include <optional>
#include <string>
#include <vector>

#include "lasernet/convert/checkpoint.h"
#include "lasernet/convert/onnx_import.h"

namespace lasernet::convert {

struct ConvertOptions {
  std::optional<std::string> config_json;  // overrides a configuration stored in the checkpoint
  std::string config_source = "--config";
  // Removed from the front of parameter names (e.g. "model." from a Lightning module). A "module."
  // prefix that every name carries (DataParallel) is removed without asking.
  std::vector<std::string> strip_prefixes;
  bool strict = false;  // unused checkpoint entries become an error
  // A config_json that differs from the one stored in the checkpoint is an error naming the first
  // difference, unless this is set: a stale --config would otherwise silently change the network
  // (a batch-norm eps of 0.1 for 1e-5 moves outputs by 10%).
  bool override_config = false;
};

struct ConversionReport {
  std::size_t tensors_written = 0;
  std::string config_origin;               // "--config" or "checkpoint"
  std::vector<std::string> unused;         // checkpoint entries the network does not read
  std::vector<std::string> training_only;  // skipped bookkeeping buffers (num_batches_tracked)
};

// Maps the checkpoint's names onto the canonical ones, checks every shape against the
// configuration (all of it, the detector's sections too) and writes the .lnw file. Missing parameters, misshapen or
// non-floating ones, a missing configuration, and (with strict) unused entries throw FormatError naming them all.
ConversionReport convert_checkpoint(const Checkpoint& checkpoint, const ConvertOptions& options,
                                    const std::string& output_path);

// An imported ONNX graph plus the configuration ONNX does not carry (options.config_json: input,
// head classes and components, projection, post-processing; no `modules`, which the graph replaces)
// to a .lnw whose configuration holds the graph in its `graph` section. Refuses, naming both
// sides, a configuration with modules, an input channel count or fixed input size that differs
// from the ONNX input's, and a head whose channels disagree with the classes and components.
ConversionReport convert_onnx(const OnnxImport& model, const ConvertOptions& options, const std::string& output_path);

// The converted model at model_path with options.config_json in place of its configuration: its
// tensors and activation scales as they are, the configuration checked against them as a
// conversion checks it. For post-processing settings tuned after conversion, without the
// checkpoint: a configuration that differs from the model's outside `postprocess` throws
// FormatError naming the first difference, unless options.override_config is set.
ConversionReport reconfigure_model(const std::string& model_path, const ConvertOptions& options,
                                   const std::string& output_path);

}  // namespace lasernet::convert
