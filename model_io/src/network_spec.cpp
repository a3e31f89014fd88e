#include "lasernet/model_io/network_spec.h"

#include <map>

#include "lasernet/model_io/format_error.h"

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
  if (config.graph)
    throw FormatError("the configuration has a graph section, not the modules of a LaserNet: it has no module layout");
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

namespace {

// The layer names are the engine's names of the values (describe_steps, activation scale records):
// parameter prefixes for convolutions and batch norms, the block's prefix for the rest.
class Lowering {
 public:
  Lowering(GraphSpec& graph, double eps) : g_(graph), eps_(eps) {}

  std::string conv(const ConvSpec& c, const std::string& input) {
    LayerSpec l;
    l.op = c.transposed ? LayerOp::kConvTranspose : LayerOp::kConv;
    l.name = c.name;
    l.inputs = {input};
    l.in_channels = c.in_channels;
    l.out_channels = c.out_channels;
    l.kernel_h = c.kernel_h, l.kernel_w = c.kernel_w;
    l.stride_h = c.stride_h, l.stride_w = c.stride_w;
    l.pad_h = c.pad_h, l.pad_w = c.pad_w;
    l.output_pad_h = c.output_pad_h, l.output_pad_w = c.output_pad_w;
    l.weight = c.name + ".weight";
    if (c.has_bias) l.bias = c.name + ".bias";
    std::string out = add(std::move(l));
    if (c.batch_norm.empty()) return out;
    LayerSpec bn;
    bn.op = LayerOp::kBatchNorm;
    bn.name = c.batch_norm;
    bn.inputs = {out};
    bn.out_channels = c.out_channels;
    bn.gamma = c.batch_norm + ".weight";
    bn.beta = c.batch_norm + ".bias";
    bn.mean = c.batch_norm + ".running_mean";
    bn.var = c.batch_norm + ".running_var";
    bn.eps = eps_;
    return add(std::move(bn));
  }

  std::string op(LayerOp kind, const std::string& name, std::vector<std::string> inputs) {
    LayerSpec l;
    l.op = kind;
    l.name = name;
    l.inputs = std::move(inputs);
    return add(std::move(l));
  }

  std::string crop_like(const std::string& name, const std::string& source, const std::string& like) {
    LayerSpec l;
    l.op = LayerOp::kCrop;
    l.name = name;
    l.inputs = {source};
    l.height.like = l.width.like = like;
    return add(std::move(l));
  }

  std::string block(const ResidualBlockSpec& b, const std::string& input) {
    const std::string name = b.conv1.name.substr(0, b.conv1.name.rfind('.'));
    const std::string y = op(LayerOp::kRelu, name + ".relu1", {conv(b.conv1, input)});
    const std::string z = conv(b.conv2, y);
    const std::string skip = b.projection ? conv(*b.projection, input) : input;
    return op(LayerOp::kRelu, name + ".relu", {op(LayerOp::kAdd, name + ".add", {z, skip})});
  }

 private:
  std::string add(LayerSpec l) {
    g_.layers.push_back(std::move(l));
    return g_.layers.back().name;
  }

  GraphSpec& g_;
  double eps_;
};

}  // namespace

GraphSpec graph_spec(const ModelConfig& config) {
  if (config.graph) return *config.graph;
  const NetworkSpec spec = network_spec(config);
  GraphSpec g;
  g.input = "input";
  Lowering b(g, spec.batch_norm_eps);
  std::map<std::string, std::string> outputs = {{"input", g.input}};
  for (const ModuleSpec& m : spec.modules) {
    std::string x = outputs.at(m.input);
    if (m.upsample) {
      const std::string prefix = m.upsample->name.substr(0, m.upsample->name.rfind('.'));
      const std::string up = b.op(LayerOp::kRelu, prefix + ".up_relu", {b.conv(*m.upsample, outputs.at(m.coarse))});
      // An odd fine width has no exact multiple: the up-sampled map is cropped to the fine one.
      const std::string cropped = b.crop_like(prefix + ".crop", up, x);
      x = b.op(LayerOp::kConcat, prefix + ".concat", {x, cropped});
    }
    for (const ResidualBlockSpec& block : m.blocks) x = b.block(block, x);
    outputs[m.name] = x;
  }
  g.output = b.conv(spec.head, outputs.at(spec.modules.back().name));
  return g;
}

bool is_training_only_parameter(const std::string& name) {
  const std::string suffix = ".num_batches_tracked";
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace lasernet::model_io
