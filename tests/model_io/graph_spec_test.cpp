#include "lasernet/model_io/graph_spec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/network_spec.h"
#include "model_io_test_support.h"

namespace lasernet::model_io {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

// The tiny configuration with its modules replaced by the graph they imply: a configuration
// whose network is given as a graph section, as an ONNX import writes it.
json graph_config() {
  json j = json::parse(testing::tiny_config_json());
  const GraphSpec lowered = graph_spec(parse_model_config(testing::tiny_config_json(), "tiny"));
  for (const char* key : {"modules", "downsample_stride", "upsample_kernel", "batch_norm_eps"}) j.erase(key);
  j["graph"] = json::parse(graph_section_json(lowered));
  return j;
}

std::string error_of(const json& j) {
  try {
    parse_model_config(j.dump(), "cfg.json");
  } catch (const FormatError& e) {
    return e.what();
  }
  return "no error";
}

json& layer(json& j, const std::string& name) {
  for (json& l : j["graph"]["layers"])
    if (l["name"] == name) return l;
  throw std::logic_error("no layer " + name);
}

TEST(GraphSpec, TheSectionReadsBackToTheGraphItWasWrittenFrom) {
  const GraphSpec lowered = graph_spec(parse_model_config(testing::tiny_config_json(), "tiny"));
  const ModelConfig config = parse_model_config(graph_config().dump(), "graph.json");
  ASSERT_TRUE(config.graph.has_value());
  const GraphSpec& read = *config.graph;
  EXPECT_EQ(read.input, lowered.input);
  EXPECT_EQ(read.output, lowered.output);
  ASSERT_EQ(read.layers.size(), lowered.layers.size());
  for (std::size_t i = 0; i < read.layers.size(); ++i) {
    const LayerSpec &a = read.layers[i], &b = lowered.layers[i];
    EXPECT_EQ(a.op, b.op) << i;
    EXPECT_EQ(a.name, b.name) << i;
    EXPECT_EQ(a.inputs, b.inputs) << i;
    EXPECT_EQ(a.weight_shape(), b.weight_shape()) << i;
    EXPECT_EQ(std::tie(a.stride_h, a.stride_w, a.pad_h, a.pad_w, a.output_pad_h, a.output_pad_w),
              std::tie(b.stride_h, b.stride_w, b.pad_h, b.pad_w, b.output_pad_h, b.output_pad_w))
        << i;
    EXPECT_EQ(std::tie(a.weight, a.bias, a.gamma, a.beta, a.mean, a.var),
              std::tie(b.weight, b.bias, b.gamma, b.beta, b.mean, b.var))
        << i;
    EXPECT_EQ(a.eps, b.eps) << i;
    EXPECT_EQ(std::tie(a.height.like, a.height.limit, a.width.like, a.width.limit),
              std::tie(b.height.like, b.height.limit, b.width.like, b.width.limit))
        << i;
  }
  // The same parameters, so the same weight file serves both descriptions.
  const auto p = expected_parameters(read), q = expected_parameters(lowered);
  ASSERT_EQ(p.size(), q.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    EXPECT_EQ(std::tie(p[i].name, p[i].shape), std::tie(q[i].name, q[i].shape));
}

TEST(GraphSpec, LoweringFollowsTheModulesLayerForLayer) {
  // Per block conv1, bn1, relu1, conv2, bn2, add, relu, and a skip conv and bn where it projects;
  // per aggregation the up-sampling conv, bn, relu, crop and concat; then the head.
  const ModelConfig config = parse_model_config(testing::tiny_config_json(), "tiny");
  const NetworkSpec spec = network_spec(config);
  std::size_t expected = 1;  // head
  for (const ModuleSpec& m : spec.modules) {
    if (m.upsample) expected += 5;
    for (const ResidualBlockSpec& b : m.blocks) expected += 7 + (b.projection ? 2 : 0);
  }
  const GraphSpec g = graph_spec(config);
  EXPECT_EQ(g.layers.size(), expected);
  EXPECT_EQ(g.output, "head");
  EXPECT_EQ(g.layers.back().bias, "head.bias");
  const auto crop =
      std::find_if(g.layers.begin(), g.layers.end(), [](const LayerSpec& l) { return l.op == LayerOp::kCrop; });
  ASSERT_NE(crop, g.layers.end());
  EXPECT_EQ(crop->name, "aggregate_1b.crop");
  EXPECT_EQ(crop->height.like, "extract_1a.blocks.0.relu");
  EXPECT_EQ(crop->width.like, "extract_1a.blocks.0.relu");
}

TEST(GraphSpec, InconsistentGraphsAreRefusedNamingTheLayer) {
  json j = graph_config();
  layer(j, "extract_2a.blocks.0.conv1")["channels"][0] = 7;
  EXPECT_THAT(error_of(j), HasSubstr("graph layer 9 ('extract_2a.blocks.0.conv1', conv) takes 7 channels, its input "
                                     "'extract_1a.blocks.0.relu' has 4"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.add")["inputs"][1] = "nowhere";
  EXPECT_THAT(error_of(j),
              HasSubstr("('extract_1a.blocks.0.add', add) reads 'nowhere', which no earlier layer produces"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.add")["inputs"] = {"extract_1a.blocks.0.bn2", "input"};
  EXPECT_THAT(error_of(j), HasSubstr("adds 'extract_1a.blocks.0.bn2' (4 channels) to 'input' (5)"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.relu1")["name"] = "extract_1a.blocks.0.bn1";
  EXPECT_THAT(error_of(j), HasSubstr("has the name of an earlier layer"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.relu1")["op"] = "sigmoid";
  EXPECT_THAT(error_of(j), HasSubstr("graph.layers[2].op' is 'sigmoid', not a layer the engine runs"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.bn1")["epsilon"] = 1e-3;
  EXPECT_THAT(error_of(j), HasSubstr("graph.layers[1].epsilon' is not a known field; did you mean 'eps'?"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.bn1")["channels"] = 5;
  EXPECT_THAT(error_of(j), HasSubstr("normalises 5 channels, its input 'extract_1a.blocks.0.conv1' has 4"));
  j = graph_config();
  layer(j, "extract_1a.blocks.0.conv2")["weight"] = "extract_1a.blocks.0.conv1.weight";
  EXPECT_THAT(error_of(j), HasSubstr("reads parameter 'extract_1a.blocks.0.conv1.weight' as [4, 4, 3, 3], an earlier "
                                     "layer as [4, 5, 3, 3]"));
  j = graph_config();
  layer(j, "aggregate_1b.crop")["width"] = {{"like", "later"}};
  EXPECT_THAT(error_of(j), HasSubstr("crops to the size of 'later', which no earlier layer produces"));
  j = graph_config();
  layer(j, "aggregate_1b.up")["stride"] = {1, 17};
  EXPECT_THAT(error_of(j), HasSubstr(".stride[1]' must be in [1, 16], found 17"));
  j = graph_config();
  j["graph"]["output"] = "extract_1a.blocks.0.relu";
  EXPECT_THAT(error_of(j), HasSubstr("'graph.output' 'extract_1a.blocks.0.relu' has 4 channels, the head's classes and "
                                     "components need 44"));
  j = graph_config();
  j["graph"]["output"] = "missing";
  EXPECT_THAT(error_of(j), HasSubstr("graph output 'missing' is not a layer of the graph"));
  j = graph_config();
  j["modules"] = json::parse(testing::tiny_config_json())["modules"];
  EXPECT_THAT(error_of(j), HasSubstr("field 'modules' cannot stand beside a 'graph' section"));
  j = graph_config();
  j["graph"]["layers"] = json::array();
  EXPECT_THAT(error_of(j), HasSubstr("'graph.layers' must be an array of 1 to 16384 layers, found 0 layers"));
}

TEST(GraphSpec, AConfigurationWithAGraphHasNoModuleLayout) {
  const ModelConfig config = parse_model_config(graph_config().dump(), "graph.json");
  EXPECT_THROW(network_spec(config), FormatError);
  EXPECT_EQ(graph_spec(config).layers.size(), config.graph->layers.size());
}

}  // namespace
}  // namespace lasernet::model_io
