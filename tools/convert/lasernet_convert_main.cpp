// lasernet-convert: a PyTorch checkpoint (torch.save zip or safetensors) or an ONNX model to a .lnw
// weight file, or a .lnw weight file to one with another configuration.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/convert/checkpoint.h"
#include "lasernet/convert/converter.h"
#include "lasernet/model_io/file_bytes.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-convert --checkpoint FILE.pt|FILE.safetensors --output FILE.lnw\n"
    "                        [--config CONFIG.json [--override-config]] [--state-dict-key KEY]\n"
    "                        [--strip-prefix PREFIX]... [--strict]\n"
    "       lasernet-convert --onnx MODEL.onnx --config CONFIG.json --output FILE.lnw\n"
    "       lasernet-convert --model MODEL.lnw --config CONFIG.json [--override-config] --output FILE.lnw\n"
    "  --onnx             an ONNX model (any exporter, opset 9 or later); its graph is the network, and\n"
    "                     --config gives the rest: input, head classes and components, projection,\n"
    "                     post-processing, and no modules (docs/model-config.md)\n"
    "  --model            a converted model whose configuration --config replaces, its weights and\n"
    "                     int8 activation scales kept: post-processing tuned after conversion.\n"
    "                     Anything else that differs from the model's own needs --override-config\n"
    "  --config           model configuration (default: the one stored in the checkpoint)\n"
    "  --override-config  use --config even where it contradicts the checkpoint's or model's own (an\n"
    "                     error otherwise)\n"
    "  --state-dict-key   the checkpoint entry holding the state dict (default: state_dict, model,\n"
    "                     model_state_dict, net, else the top level)\n"
    "  --strip-prefix     remove PREFIX from the front of parameter names (repeatable)\n"
    "  --strict           fail when the checkpoint has entries the network does not use\n";

// Writing the output over an input would destroy the input on any later failure, and an output
// equal to the checkpoint is almost always a slip of the command line.
void refuse_overwriting_input(const std::string& output, const std::string& input, const char* what) {
  std::error_code ec;
  if (!input.empty() && std::filesystem::exists(output, ec) && std::filesystem::equivalent(output, input, ec))
    throw std::invalid_argument("--output " + output + " is the " + what + " itself; write the weight file elsewhere");
}

}  // namespace

int main(int argc, char** argv) {
  std::string checkpoint_path, onnx_path, model_path, output_path, config_path;
  lasernet::convert::ConvertOptions options;
  lasernet::convert::CheckpointOptions checkpoint_options;
  try {
    for (lasernet::tools::ArgumentReader arg(argc, argv, {"--strict", "--override-config"}); arg.next();) {
      if (arg.help()) {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (arg.is("--checkpoint"))
        checkpoint_path = arg.value();
      else if (arg.is("--onnx"))
        onnx_path = arg.value();
      else if (arg.is("--model"))
        model_path = arg.value();
      else if (arg.is("--output"))
        output_path = arg.value();
      else if (arg.is("--config"))
        config_path = arg.value();
      else if (arg.is("--strip-prefix"))
        options.strip_prefixes.push_back(arg.value());
      else if (arg.is("--strict"))
        options.strict = true;
      else if (arg.is("--override-config"))
        options.override_config = true;
      else if (arg.is("--state-dict-key"))
        checkpoint_options.state_dict_key = arg.value();
      else
        arg.reject();
    }
    int routes = 0;
    for (const std::string* route : {&checkpoint_path, &onnx_path, &model_path}) routes += route->empty() ? 0 : 1;
    if (routes > 1) throw std::invalid_argument("--checkpoint, --onnx and --model are three routes: give one of them");
    if (routes == 0 || output_path.empty())
      throw std::invalid_argument("--output and one of --checkpoint, --onnx and --model are required");
    if (!onnx_path.empty()) {
      if (config_path.empty())
        throw std::invalid_argument("--onnx needs --config: ONNX carries no classes or projection");
      if (options.strict || options.override_config || !options.strip_prefixes.empty() ||
          !checkpoint_options.state_dict_key.empty())
        throw std::invalid_argument(
            "--strict, --override-config, --strip-prefix and --state-dict-key apply to checkpoints, not --onnx");
    }
    if (!model_path.empty()) {
      if (config_path.empty()) throw std::invalid_argument("--model needs --config: the configuration to write");
      if (options.strict || !options.strip_prefixes.empty() || !checkpoint_options.state_dict_key.empty())
        throw std::invalid_argument("--strict, --strip-prefix and --state-dict-key apply to checkpoints, not --model");
    }
    if (options.override_config && config_path.empty()) throw std::invalid_argument("--override-config needs --config");
    refuse_overwriting_input(output_path, checkpoint_path, "checkpoint");
    refuse_overwriting_input(output_path, onnx_path, "ONNX model");
    refuse_overwriting_input(output_path, model_path, "--model file");
    refuse_overwriting_input(output_path, config_path, "--config file");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-convert: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    if (!config_path.empty()) {
      options.config_json = lasernet::model_io::read_text_file(config_path);
      options.config_source = config_path;
    }
    if (!model_path.empty()) {
      const lasernet::convert::ConversionReport report =
          lasernet::convert::reconfigure_model(model_path, options, output_path);
      std::printf("wrote %s: %zu tensors and the activation scales of %s, configuration from %s\n", output_path.c_str(),
                  report.tensors_written, model_path.c_str(), report.config_origin.c_str());
      return lasernet::tools::finish_stdout("lasernet-convert");
    }
    if (!onnx_path.empty()) {
      const lasernet::convert::OnnxImport model = lasernet::convert::read_onnx(onnx_path);
      const lasernet::convert::ConversionReport report = lasernet::convert::convert_onnx(model, options, output_path);
      std::printf("wrote %s: %zu layers, %zu tensors from %s (ONNX opset %lld, %s), configuration from %s\n",
                  output_path.c_str(), model.graph.layers.size(), report.tensors_written, onnx_path.c_str(),
                  static_cast<long long>(model.opset),
                  model.producer.empty() ? "unknown producer" : model.producer.c_str(), report.config_origin.c_str());
      return lasernet::tools::finish_stdout("lasernet-convert");
    }
    const lasernet::convert::Checkpoint checkpoint =
        lasernet::convert::read_checkpoint(checkpoint_path, checkpoint_options);
    const lasernet::convert::ConversionReport report =
        lasernet::convert::convert_checkpoint(checkpoint, options, output_path);
    std::printf("wrote %s: %zu tensors from %s (%s), configuration from %s\n", output_path.c_str(),
                report.tensors_written, checkpoint_path.c_str(), checkpoint.format.c_str(),
                report.config_origin.c_str());
    if (!report.training_only.empty())
      std::printf("skipped %zu training-only buffers (num_batches_tracked)\n", report.training_only.size());
    for (const std::string& name : report.unused) std::printf("unused: %s\n", name.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-convert: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-convert");
}
