#include "lasernet/convert/converter.h"

#include <map>
#include <nlohmann/json.hpp>

#include "lasernet/detector/detector_config.h"
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;

bool starts_with(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

// The first field at which `given` and `stored` differ ("batch_norm_eps: 0.1 here, 1e-05 stored"),
// or "" when they are the same document; `holder` names where `stored` came from ("checkpoint").
// JSON numbers compare by value, so 1e-5 equals 1e-05.
std::string first_difference(const nlohmann::json& given, const nlohmann::json& stored, const std::string& path,
                             const std::string& holder) {
  const std::string here = path.empty() ? "(the document)" : path;
  if (given.is_object() && stored.is_object()) {
    for (const auto& [key, value] : given.items()) {
      const std::string field = path.empty() ? key : path + "." + key;
      if (!stored.contains(key)) return "'" + field + "' is set in --config and absent from the " + holder + "'s";
      const std::string inner = first_difference(value, stored[key], field, holder);
      if (!inner.empty()) return inner;
    }
    for (const auto& [key, value] : stored.items())
      if (!given.contains(key))
        return "'" + (path.empty() ? key : path + "." + key) + "' is in the " + holder + "'s and absent from --config";
    return "";
  }
  if (given.is_array() && stored.is_array() && given.size() == stored.size()) {
    for (std::size_t i = 0; i < given.size(); ++i) {
      const std::string inner = first_difference(given[i], stored[i], path + "[" + std::to_string(i) + "]", holder);
      if (!inner.empty()) return inner;
    }
    return "";
  }
  if (given == stored) return "";
  return "'" + here + "' is " + given.dump() + " in --config and " + stored.dump() + " in the " + holder;
}

std::string join_names(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += "\n  " + n;
  return s;
}

}  // namespace

ConversionReport convert_checkpoint(const Checkpoint& checkpoint, const ConvertOptions& options,
                                    const std::string& output_path) {
  ConversionReport report;
  std::string config_json;
  if (options.config_json) {
    config_json = *options.config_json;
    report.config_origin = options.config_source;
  } else if (checkpoint.config_json) {
    config_json = *checkpoint.config_json;
    report.config_origin = "checkpoint";
  } else {
    throw FormatError("the checkpoint stores no model configuration: pass one with --config");
  }
  const model_io::ModelConfig config = model_io::parse_model_config(config_json, report.config_origin);
  detector::parse_detector_config(config_json, report.config_origin);
  if (options.config_json && checkpoint.config_json && !options.override_config) {
    nlohmann::json stored;
    try {
      stored = nlohmann::json::parse(*checkpoint.config_json);
    } catch (const nlohmann::json::exception&) {
      // An unreadable stored configuration contradicts nothing: --config replaces it.
    }
    const std::string difference =
        stored.is_null() ? "" : first_difference(nlohmann::json::parse(config_json), stored, "", "checkpoint");
    if (!difference.empty())
      throw FormatError("--config (" + options.config_source +
                        ") contradicts the configuration stored in the checkpoint: " + difference +
                        "; pass --override-config to convert with --config anyway");
  }
  const std::vector<model_io::ParameterSpec> expected = model_io::expected_parameters(model_io::graph_spec(config));

  bool all_module_prefixed = !checkpoint.tensors.empty();
  for (const CheckpointTensor& t : checkpoint.tensors)
    all_module_prefixed = all_module_prefixed && starts_with(t.name, "module.");
  std::map<std::string, const CheckpointTensor*> by_name;
  for (const CheckpointTensor& t : checkpoint.tensors) {
    std::string name = all_module_prefixed ? t.name.substr(7) : t.name;
    for (const std::string& prefix : options.strip_prefixes)
      if (starts_with(name, prefix)) {
        name = name.substr(prefix.size());
        break;
      }
    if (!by_name.emplace(name, &t).second)
      throw FormatError("checkpoint entries '" + by_name[name]->name + "' and '" + t.name + "' both map to '" + name +
                        "'");
  }

  std::vector<std::string> missing, problems;
  std::vector<model_io::TensorToWrite> tensors;
  std::map<std::string, bool> used;
  for (const model_io::ParameterSpec& p : expected) {
    const auto it = by_name.find(p.name);
    if (it == by_name.end()) {
      missing.push_back(p.name + " " + model_io::shape_to_string(p.shape));
      continue;
    }
    used[p.name] = true;
    const CheckpointTensor& t = *it->second;
    if (!t.floating)
      problems.push_back(t.name + " is " + t.dtype + ", expected a floating-point tensor");
    else if (t.shape != p.shape)
      problems.push_back(t.name + " has shape " + model_io::shape_to_string(t.shape) + ", the configuration implies " +
                         model_io::shape_to_string(p.shape));
    else
      tensors.push_back({p.name, p.shape, t.values.data()});
  }
  for (const auto& [name, tensor] : by_name) {
    if (used.count(name)) continue;
    if (model_io::is_training_only_parameter(name))
      report.training_only.push_back(tensor->name);
    else
      report.unused.push_back(tensor->name);
  }
  for (const std::string& name : checkpoint.non_tensor_entries) report.unused.push_back(name + " (not a tensor)");

  if (!missing.empty())
    throw FormatError(std::to_string(missing.size()) +
                      " parameter(s) of the configuration are missing from the checkpoint:" + join_names(missing) +
                      (report.unused.empty() ? "" : "\nentries it has that are unused:" + join_names(report.unused)));
  if (!problems.empty())
    throw FormatError("checkpoint parameters do not fit the configuration:" + join_names(problems));
  if (options.strict && !report.unused.empty())
    throw FormatError("checkpoint entries unused by the network (strict mode):" + join_names(report.unused));
  model_io::write_weight_file(output_path, config_json, tensors);
  report.tensors_written = tensors.size();
  return report;
}

ConversionReport convert_onnx(const OnnxImport& model, const ConvertOptions& options, const std::string& output_path) {
  if (!options.config_json)
    throw FormatError(
        "an ONNX model carries no input description, classes or post-processing: pass them with --config");
  const std::string& source = options.config_source;
  nlohmann::json config;
  try {
    config = nlohmann::json::parse(*options.config_json);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(source + ": model config is not valid JSON: " + e.what());
  }
  if (!config.is_object()) throw FormatError(source + ": model config must be an object");
  for (const char* key : {"modules", "downsample_stride", "upsample_kernel", "batch_norm_eps", "graph"})
    if (config.contains(key))
      throw FormatError(source + ": has a '" + key +
                        "' field; with --onnx the ONNX graph is the network, and the "
                        "configuration describes only its input, head and detector (docs/model-config.md)");
  const nlohmann::json* input = config.contains("input") && config["input"].is_object() ? &config["input"] : nullptr;
  auto declared = [&](const char* key) {
    return input && (*input).contains(key) && (*input)[key].is_number_integer() ? (*input)[key].get<std::int64_t>()
                                                                                : -1;
  };
  const std::pair<const char*, std::int64_t> fixed[] = {
      {"channels", model.input_channels}, {"height", model.input_height}, {"width", model.input_width}};
  for (const auto& [key, onnx_value] : fixed)
    if (onnx_value > 0 && declared(key) >= 0 && declared(key) != onnx_value)
      throw FormatError(source + ": input." + key + " is " + std::to_string(declared(key)) +
                        ", the ONNX model's input '" + model.graph.input + "' has " + std::to_string(onnx_value));
  config["graph"] = nlohmann::json::parse(model_io::graph_section_json(model.graph));
  const std::string config_json = config.dump(1);
  model_io::parse_model_config(config_json, source);
  detector::parse_detector_config(config_json, source);
  std::vector<model_io::TensorToWrite> tensors;
  for (const ImportedParameter& p : model.parameters) tensors.push_back({p.name, p.shape, p.values.data()});
  model_io::write_weight_file(output_path, config_json, tensors);
  ConversionReport report;
  report.tensors_written = tensors.size();
  report.config_origin = source;
  return report;
}

ConversionReport reconfigure_model(const std::string& model_path, const ConvertOptions& options,
                                   const std::string& output_path) {
  if (!options.config_json)
    throw FormatError("--model needs --config: the configuration to write in place of the model's");
  const model_io::WeightFile model = model_io::WeightFile::open(model_path);
  const std::string& config_json = *options.config_json;
  model_io::parse_model_config(config_json, options.config_source);
  detector::parse_detector_config(config_json, options.config_source);
  if (!options.override_config) {
    nlohmann::json given = nlohmann::json::parse(config_json);
    nlohmann::json stored = nlohmann::json::parse(model.config().json);
    given.erase("postprocess");
    stored.erase("postprocess");
    const std::string difference = first_difference(given, stored, "", "model");
    if (!difference.empty())
      throw FormatError("--config (" + options.config_source + ") changes more than the post-processing of " +
                        model_path + ": " + difference + "; pass --override-config to write it anyway");
  }
  const std::vector<model_io::TensorToWrite> tensors = model_io::tensors_to_write(model);
  model_io::write_weight_file(output_path, config_json, tensors, model.activation_scales());
  ConversionReport report;
  report.tensors_written = tensors.size();
  report.config_origin = options.config_source;
  return report;
}

}  // namespace lasernet::convert
