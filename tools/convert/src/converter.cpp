#include "lasernet/convert/converter.h"

#include <map>

#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;

bool starts_with(const std::string& s, const std::string& prefix) { return s.compare(0, prefix.size(), prefix) == 0; }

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
  const std::vector<model_io::ParameterSpec> expected = model_io::expected_parameters(model_io::network_spec(config));

  bool all_module_prefixed = !checkpoint.tensors.empty();
  for (const CheckpointTensor& t : checkpoint.tensors) all_module_prefixed = all_module_prefixed && starts_with(t.name, "module.");
  std::map<std::string, const CheckpointTensor*> by_name;
  for (const CheckpointTensor& t : checkpoint.tensors) {
    std::string name = all_module_prefixed ? t.name.substr(7) : t.name;
    for (const std::string& prefix : options.strip_prefixes)
      if (starts_with(name, prefix)) {
        name = name.substr(prefix.size());
        break;
      }
    if (!by_name.emplace(name, &t).second)
      throw FormatError("checkpoint entries '" + by_name[name]->name + "' and '" + t.name + "' both map to '" + name + "'");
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
    throw FormatError(std::to_string(missing.size()) + " parameter(s) of the configuration are missing from the checkpoint:" +
                      join_names(missing) + (report.unused.empty() ? "" : "\nentries it has that are unused:" + join_names(report.unused)));
  if (!problems.empty()) throw FormatError("checkpoint parameters do not fit the configuration:" + join_names(problems));
  if (options.strict && !report.unused.empty())
    throw FormatError("checkpoint entries unused by the network (strict mode):" + join_names(report.unused));
  model_io::write_weight_file(output_path, config_json, tensors);
  report.tensors_written = tensors.size();
  return report;
}

}  // namespace lasernet::convert
