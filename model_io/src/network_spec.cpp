#include "lasernet/model_io/network_spec.h"

namespace lasernet::model_io {
namespace {

ConvSpec conv(std::string name, std::int64_t in, std::int64_t out, std::int64_t kernel,
              std::array<std::int64_t, 2> stride, std::string batch_norm) {
  ConvSpec c;
  c.name = std::move(name);
  c.in_channels = in;
  c.out_channels = out;
  c.kernel_h = c.kernel_w = kernel;
  c.stride_h = stride[0];
  c.stride_w = stride[1];
  c.pad_h = c.pad_w = kernel / 2;
  c.batch_norm = std::move(batch_norm);
  return c;
}

std::vector<ResidualBlockSpec> residual_stack(const std::string& prefix, std::int64_t in, std::int64_t width,
                                              std::int64_t blocks, std::array<std::int64_t, 2> first_stride) {
  std::vector<ResidualBlockSpec> stack;
  for (std::int64_t i = 0; i < blocks; ++i) {
    const std::string p = prefix + ".blocks." + std::to_string(i) + ".";
    const std::int64_t block_in = i == 0 ? in : width;
    const std::array<std::int64_t, 2> stride = i == 0 ? first_stride : std::array<std::int64_t, 2>{1, 1};
    ResidualBlockSpec block;
    block.conv1 = conv(p + "conv1", block_in, width, 3, stride, p + "bn1");
    block.conv2 = conv(p + "conv2", width, width, 3, {1, 1}, p + "bn2");
    if (stride[0] != 1 || stride[1] != 1 || block_in != width)
      block.projection = conv(p + "skip_conv", block_in, width, 1, stride, p + "skip_bn");
    stack.push_back(std::move(block));
  }
  return stack;
}

// Same rule as tools/reference/lasernet_model.py: (n - 1) s - 2 p + k + op = s n.
void set_upsample_padding(std::int64_t kernel, std::int64_t stride, std::int64_t& pad, std::int64_t& output_pad) {
  const std::int64_t excess = kernel - stride;
  pad = (excess + 1) / 2;
  output_pad = 2 * pad - excess;
}

}  // namespace

std::vector<std::int64_t> ConvSpec::weight_shape() const {
  if (transposed) return {in_channels, out_channels, kernel_h, kernel_w};
  return {out_channels, in_channels, kernel_h, kernel_w};
}

NetworkSpec network_spec(const ModelConfig& config) {
  NetworkSpec spec;
  spec.input_channels = config.input_channels;
  spec.batch_norm_eps = config.batch_norm_eps;
  const std::array<std::int64_t, 2> unit{1, 1};
  const char* extraction[3][2] = {{"1a", "input"}, {"2a", "1a"}, {"3a", "2a"}};
  for (const auto& [name, input] : extraction) {
    const ModuleConfig& m = config.module(name);
    const std::int64_t in = std::string(input) == "input" ? config.input_channels : config.module(input).width;
    ModuleSpec module;
    module.name = name;
    module.input = input;
    module.width = m.width;
    module.blocks = residual_stack(std::string("extract_") + name, in, m.width, m.blocks,
                                   std::string(name) == "1a" ? unit : config.downsample_stride);
    spec.modules.push_back(std::move(module));
  }
  const char* aggregation[3][3] = {{"1b", "1a", "2a"}, {"2b", "2a", "3a"}, {"1c", "1b", "2b"}};
  for (const auto& [name, fine, coarse] : aggregation) {
    const ModuleConfig& m = config.module(name);
    const std::string prefix = std::string("aggregate_") + name;
    ModuleSpec module;
    module.name = name;
    module.input = fine;
    module.coarse = coarse;
    module.width = m.width;
    ConvSpec up;
    up.name = prefix + ".up";
    up.transposed = true;
    up.in_channels = config.module(coarse).width;
    up.out_channels = m.width;
    up.kernel_h = config.upsample_kernel[0];
    up.kernel_w = config.upsample_kernel[1];
    up.stride_h = config.downsample_stride[0];
    up.stride_w = config.downsample_stride[1];
    set_upsample_padding(up.kernel_h, up.stride_h, up.pad_h, up.output_pad_h);
    set_upsample_padding(up.kernel_w, up.stride_w, up.pad_w, up.output_pad_w);
    up.batch_norm = prefix + ".up_bn";
    module.upsample = up;
    module.blocks = residual_stack(prefix, config.module(fine).width + m.width, m.width, m.blocks, unit);
    spec.modules.push_back(std::move(module));
  }
  spec.head = conv("head", config.module("1c").width, config.head_channels(), 1, unit, "");
  spec.head.has_bias = true;
  return spec;
}

std::vector<ParameterSpec> expected_parameters(const NetworkSpec& spec) {
  std::vector<ParameterSpec> params;
  auto add_conv = [&](const ConvSpec& c) {
    params.push_back({c.name + ".weight", c.weight_shape()});
    if (c.has_bias) params.push_back({c.name + ".bias", {c.out_channels}});
    if (!c.batch_norm.empty())
      for (const char* field : {".weight", ".bias", ".running_mean", ".running_var"})
        params.push_back({c.batch_norm + field, {c.out_channels}});
  };
  for (const ModuleSpec& m : spec.modules) {
    if (m.upsample) add_conv(*m.upsample);
    for (const ResidualBlockSpec& b : m.blocks) {
      add_conv(b.conv1);
      add_conv(b.conv2);
      if (b.projection) add_conv(*b.projection);
    }
  }
  add_conv(spec.head);
  return params;
}

bool is_training_only_parameter(const std::string& name) {
  const std::string suffix = ".num_batches_tracked";
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string shape_to_string(const std::vector<std::int64_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

}  // namespace lasernet::model_io
