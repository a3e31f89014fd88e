#include "lasernet/model_io/model_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "lasernet/model_io/config_keys.h"
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/network_spec.h"
#include "model_io_test_support.h"

namespace lasernet::model_io {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::string& json_text) {
  try {
    parse_model_config(json_text, "cfg.json");
  } catch (const FormatError& e) {
    return e.what();
  }
  return "no error";
}

std::string with(const std::string& pointer, const nlohmann::json& value) {
  nlohmann::json j = nlohmann::json::parse(testing::tiny_config_json());
  j[nlohmann::json::json_pointer(pointer)] = value;
  return j.dump();
}

std::string without(const std::string& pointer) {
  nlohmann::json j = nlohmann::json::parse(testing::tiny_config_json());
  const nlohmann::json::json_pointer p(pointer);
  j[p.parent_pointer()].erase(p.back());
  return j.dump();
}

TEST(ModelConfig, ParsesTheShippedDefault) {
  const ModelConfig c = load_model_config(LASERNET_SOURCE_DIR "/models/lasernet-64x512.json");
  EXPECT_EQ(c.input_channels, 5);
  EXPECT_EQ(c.input_width, 512);
  EXPECT_EQ(c.module("3a").width, 128);
  EXPECT_EQ(c.module("1b").blocks, 2);
  EXPECT_EQ(c.downsample_stride[1], 2);
  // 3 classes + background, then (3 + 1 + 1) components x 8 values.
  EXPECT_EQ(c.head_channels(), 4 + 5 * 8);
}

// A directory passed where the config goes once failed with the stream's own
// "basic_filebuf::underflow error", which names neither the path nor the problem.
TEST(ModelConfig, UnreadablePathsAreNamed) {
  const std::string directory = LASERNET_SOURCE_DIR "/models";
  const std::string missing = LASERNET_SOURCE_DIR "/models/no-such-config.json";
  const auto message_of = [](const std::string& path) {
    try {
      load_model_config(path);
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(message_of(directory), HasSubstr(directory + ": is a directory, not a file"));
  EXPECT_THAT(message_of(missing), HasSubstr(missing + ": cannot open"));
}

TEST(ModelConfig, ErrorsNameTheField) {
  EXPECT_THAT(error_of("{"), HasSubstr("cfg.json: model config is not valid JSON"));
  EXPECT_THAT(error_of("[]"), HasSubstr("must be an object"));
  EXPECT_THAT(error_of(without("/modules/2b")), HasSubstr("'modules.2b' is missing"));
  EXPECT_THAT(error_of(with("/modules/1a/width", -3)), HasSubstr("'modules.1a.width' must be in [1, 65536], found -3"));
  EXPECT_THAT(error_of(with("/modules/1a/width", "wide")), HasSubstr("'modules.1a.width' must be an integer"));
  EXPECT_THAT(error_of(with("/modules/4z", {{"width", 1}, {"blocks", 1}})),
              HasSubstr("'modules.4z' is not a LaserNet module"));
  EXPECT_THAT(error_of(with("/downsample_stride", {1})), HasSubstr("'downsample_stride' must be an array of 2"));
  EXPECT_THAT(error_of(with("/upsample_kernel", {1, 1})),
              HasSubstr("'upsample_kernel[1]' is smaller than the down-sampling stride"));
  EXPECT_THAT(error_of(with("/upsample_kernel", {2, 4})),
              HasSubstr("'upsample_kernel[0]' = 2 cannot up-sample by stride 1"));
  EXPECT_THAT(error_of(with("/head/components", {3, 1})),
              HasSubstr("'head.components' must be an array with one count per class (3)"));
  EXPECT_THAT(error_of(with("/head/classes", {"car", "car", "bike"})), HasSubstr("names car twice"));
  EXPECT_THAT(error_of(with("/format", "other")), HasSubstr("'format' must be \"lasernet-config\""));
  EXPECT_THAT(error_of(with("/batch_norm_eps", 0)), HasSubstr("'batch_norm_eps' must be a number in (0, 1)"));
  EXPECT_THAT(error_of(with("/version", 2)), HasSubstr("'version' must be in [1, 1]"));
}

TEST(NetworkSpec, ProjectsExactlyWhereTheShapeChanges) {
  const NetworkSpec spec = network_spec(parse_model_config(testing::tiny_config_json(), "tiny"));
  ASSERT_EQ(spec.modules.size(), 6u);
  // 1a: 5 -> 4 channels needs a projection; 2a block 0 strides, block 1 keeps the shape.
  EXPECT_TRUE(spec.modules[0].blocks[0].projection.has_value());
  EXPECT_TRUE(spec.modules[1].blocks[0].projection.has_value());
  EXPECT_EQ(spec.modules[1].blocks[0].conv1.stride_w, 2);
  EXPECT_FALSE(spec.modules[1].blocks[1].projection.has_value());
  // 1b concatenates 1a (4) with the up-sampled 2a (4 -> 4).
  EXPECT_EQ(spec.modules[3].blocks[0].conv1.in_channels, 8);
  const ConvSpec& up = *spec.modules[3].upsample;
  EXPECT_EQ(up.weight_shape(), (std::vector<std::int64_t>{4, 4, 1, 4}));
  // Kernel 4, stride 2: padding 1 and no output padding give exactly twice the width.
  EXPECT_EQ(up.pad_w, 1);
  EXPECT_EQ(up.output_pad_w, 0);
  EXPECT_EQ((8 - 1) * up.stride_w - 2 * up.pad_w + up.kernel_w + up.output_pad_w, 16);
  EXPECT_EQ(spec.head.weight_shape(), (std::vector<std::int64_t>{44, 8, 1, 1}));
}

TEST(NetworkSpec, ParameterCountMatchesAHandCount) {
  const auto params = expected_parameters(graph_spec(parse_model_config(testing::tiny_config_json(), "tiny")));
  // Per conv: weight + 4 BN tensors. Blocks: 1a 1 (projected), 2a 2 (first projected), 3a 1
  // (projected), 1b/2b/1c 1 each (projected: concat width differs) -> 6 projected blocks, 1 plain
  // = 6 * 3 + 1 * 2 = 20 convs; 3 up-sampling convs; head weight + bias.
  EXPECT_EQ(params.size(), (20u + 3u) * 5u + 2u);
  EXPECT_TRUE(is_training_only_parameter("extract_1a.blocks.0.bn1.num_batches_tracked"));
  EXPECT_FALSE(is_training_only_parameter("extract_1a.blocks.0.bn1.running_var"));
}

TEST(ModelConfig, UnknownKeysAreErrorsThatSuggestTheNearestKnownOne) {
  // Misspelt keys used to be dropped in silence, their defaults used.
  EXPECT_THAT(error_of(with("/input/widht", 512)),
              HasSubstr("cfg.json: model config field 'input.widht' is not a known field; did you mean 'width'?"));
  EXPECT_THAT(error_of(with("/postproces", nlohmann::json::object())),
              HasSubstr("field 'postproces' is not a known field; did you mean 'postprocess'?"));
  EXPECT_THAT(error_of(with("/modules/1a/block", 2)),
              HasSubstr("'modules.1a.block' is not a known field; did you mean 'blocks'?"));
  EXPECT_THAT(error_of(with("/head/component", 2)),
              HasSubstr("'head.component' is not a known field; did you mean 'components'?"));
  EXPECT_THAT(error_of(with("/batchnorm_eps", 1e-3)), HasSubstr("did you mean 'batch_norm_eps'?"));
  // The detector's sections are the detector's to read: the network reader lets them through.
  EXPECT_EQ(error_of(with("/projection", nlohmann::json::object())), "no error");
  EXPECT_EQ(error_of(with("/postprocess", nlohmann::json::object())), "no error");
}

TEST(ModelConfig, ANumberBeyondDoubleIsAFormatError) {
  // Found by fuzz_config: nlohmann reports 1e605 as out_of_range, not parse_error, and it escaped.
  EXPECT_THAT(error_of(R"({"input": {"channels": 1e605}})"), HasSubstr("cfg.json: model config is not valid JSON"));
}

TEST(ModelConfig, RangeImageSizeIsLimitedUpFront) {
  // A width of 1e6 used to be accepted and end in std::bad_alloc after 21 s and 5 GB.
  EXPECT_THAT(error_of(with("/input/width", 1000000)), HasSubstr("'input.width' must be in [1, 16384], found 1000000"));
  EXPECT_THAT(error_of(with("/input/height", 2048)), HasSubstr("'input.height' must be in [1, 1024], found 2048"));
  EXPECT_EQ(error_of(with("/input/width", 16384)), "no error");
}

TEST(ConfigKeys, NearestNameIsTheFewestEdits) {
  EXPECT_EQ(nearest_name("score_treshold", {"score_threshold", "min_detection_score", "max_detections"}),
            "score_threshold");
  EXPECT_EQ(nearest_name("widht", {"channels", "height", "width"}), "width");
  EXPECT_EQ(nearest_name("x", {"ab", "cd"}), "ab");  // ties go to the first
}

}  // namespace
}  // namespace lasernet::model_io
