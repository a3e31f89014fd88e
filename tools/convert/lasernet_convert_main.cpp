// lasernet-convert: a PyTorch checkpoint (torch.save zip or safetensors) to a .lnw weight file.
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <sstream>
#include <string>

#include "lasernet/convert/checkpoint.h"
#include "lasernet/convert/converter.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-convert --checkpoint FILE.pt|FILE.safetensors --output FILE.lnw\n"
    "                        [--config CONFIG.json] [--strip-prefix PREFIX]... [--strict]\n"
    "  --config        model configuration (default: the one stored in the checkpoint)\n"
    "  --strip-prefix  remove PREFIX from the front of parameter names (repeatable)\n"
    "  --strict        fail when the checkpoint has entries the network does not use\n";

int usage_error(const std::string& message) {
  std::fprintf(stderr, "lasernet-convert: %s\n%s", message.c_str(), kUsage);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string checkpoint_path, output_path, config_path;
  lasernet::convert::ConvertOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](std::string& out) {
      if (i + 1 >= argc) return false;
      out = argv[++i];
      return true;
    };
    std::string prefix;
    if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (arg == "--checkpoint") {
      if (!value(checkpoint_path)) return usage_error("--checkpoint needs a file");
    } else if (arg == "--output") {
      if (!value(output_path)) return usage_error("--output needs a file");
    } else if (arg == "--config") {
      if (!value(config_path)) return usage_error("--config needs a file");
    } else if (arg == "--strip-prefix") {
      if (!value(prefix)) return usage_error("--strip-prefix needs a prefix");
      options.strip_prefixes.push_back(prefix);
    } else if (arg == "--strict") {
      options.strict = true;
    } else {
      return usage_error("unknown argument '" + arg + "'");
    }
  }
  if (checkpoint_path.empty() || output_path.empty()) return usage_error("--checkpoint and --output are required");
  try {
    if (!config_path.empty()) {
      std::ifstream in(config_path, std::ios::binary);
      if (!in) throw std::runtime_error(config_path + ": cannot open");
      std::ostringstream text;
      text << in.rdbuf();
      options.config_json = text.str();
      options.config_source = config_path;
    }
    const lasernet::convert::Checkpoint checkpoint = lasernet::convert::read_checkpoint(checkpoint_path);
    const lasernet::convert::ConversionReport report =
        lasernet::convert::convert_checkpoint(checkpoint, options, output_path);
    std::printf("wrote %s: %zu tensors from %s (%s), configuration from %s\n", output_path.c_str(),
                report.tensors_written, checkpoint_path.c_str(), checkpoint.format.c_str(), report.config_origin.c_str());
    if (!report.training_only.empty())
      std::printf("skipped %zu training-only buffers (num_batches_tracked)\n", report.training_only.size());
    for (const std::string& name : report.unused) std::printf("unused: %s\n", name.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-convert: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
