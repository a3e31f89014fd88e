#include "lasernet/convert/checkpoint.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <nlohmann/json.hpp>

#include "checkpoint_test_support.h"
#include "lasernet/convert/zip_archive.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::convert {
namespace {

using ::testing::HasSubstr;
using testing::PickleWriter;

using Files = std::vector<std::pair<std::string, std::vector<std::uint8_t>>>;

// {"w": 2x3 float32 tensor viewed transposed (stride 1, 2) from storage 0, "h": float16 storage 1}
Files torch_files(int numel0 = 6, const std::vector<std::uint8_t>& storage0 = {}) {
  PickleWriter w;
  w.proto(2).op('}').mark();
  w.str("w").tensor("FloatStorage", "0", numel0, 0, {3, 2}, {1, 3});
  w.str("h").tensor("HalfStorage", "1", 4, 0, {4}, {1});
  w.str("b").tensor("BFloat16Storage", "2", 1, 0, {1}, {1});
  w.op('u').stop();
  const std::vector<std::uint8_t> halves = {0x00, 0x3C, 0x00, 0xC0, 0x01, 0x00, 0xFF, 0x7B};  // 1, -2, 2^-24, 65504
  return {{"arch/data.pkl", w.bytes},
          {"arch/data/0", storage0.empty() ? testing::floats_as_bytes({0, 1, 2, 3, 4, 5}) : storage0},
          {"arch/data/1", halves},
          {"arch/data/2", {0x80, 0x3F}},  // bfloat16 1.0
          {"arch/version", {'3', '\n'}}};
}

std::string torch_error(const std::vector<std::uint8_t>& zip) {
  return testing::format_error_of([&] { read_torch_checkpoint(zip.data(), zip.size(), "m.pt"); });
}

TEST(TorchCheckpoint, GathersStridedViewsAndConvertsHalfPrecision) {
  const auto zip = testing::make_zip(torch_files());
  const Checkpoint c = read_torch_checkpoint(zip.data(), zip.size(), "m.pt");
  ASSERT_EQ(c.tensors.size(), 3u);
  // Element (i, j) of the view is storage[i + 3 j]: the transpose of [[0 1 2] [3 4 5]].
  EXPECT_EQ(c.tensors[0].shape, (std::vector<std::int64_t>{3, 2}));
  EXPECT_EQ(c.tensors[0].values, (std::vector<float>{0, 3, 1, 4, 2, 5}));
  EXPECT_EQ(c.tensors[1].values, (std::vector<float>{1.0f, -2.0f, 5.9604645e-8f, 65504.0f}));
  EXPECT_EQ(c.tensors[2].values, (std::vector<float>{1.0f}));
}

TEST(TorchCheckpoint, RejectsViewsOutsideTheirStorage) {
  EXPECT_THAT(torch_error(testing::make_zip(torch_files(5))),
              HasSubstr("tensor 'w': offset 0, size (3, 2) and stride (1, 3) reach past its storage of 5"));
  EXPECT_THAT(torch_error(testing::make_zip(torch_files(6, testing::floats_as_bytes({1, 2, 3})))),
              HasSubstr("storage 'arch/data/0' has 12 bytes, 6 float32 elements need 24"));
  Files missing = torch_files();
  missing.erase(missing.begin() + 2);
  EXPECT_THAT(torch_error(testing::make_zip(missing)), HasSubstr("storage 'arch/data/1' is missing"));
  EXPECT_THAT(torch_error(testing::make_zip({{"x/other", {1}}})), HasSubstr("has no <archive>/data.pkl"));
  EXPECT_THAT(torch_error(testing::make_zip(torch_files(), 8)), HasSubstr("is compressed (method 8)"));
}

TEST(ZipArchive, EveryTruncationAndChecksumFailureIsAnError) {
  const auto zip = testing::make_zip(torch_files());
  for (std::size_t len = 0; len < zip.size(); ++len)
    EXPECT_NE(torch_error({zip.begin(), zip.begin() + static_cast<std::ptrdiff_t>(len)}), "no error") << len;
  auto bad = zip;
  const ZipArchive archive(zip.data(), zip.size(), "m.pt");
  bad[archive.find("arch/data/0")->data_offset + 1] ^= 0x10;
  EXPECT_THAT(torch_error(bad), HasSubstr("zip entry 'arch/data/0' fails its CRC-32 check"));
}

// {KEY: {"w": float32 tensor of 6}} plus a "config" beside it, written by `config`.
std::vector<std::uint8_t> keyed_checkpoint(const std::string& key, const std::function<void(PickleWriter&)>& config) {
  PickleWriter w;
  w.proto(2).op('}').mark();
  w.str(key).op('}').str("w").tensor("FloatStorage", "0", 6, 0, {6}, {1}).op('s');
  w.str("config");
  config(w);
  w.op('u').stop();
  return testing::make_zip({{"arch/data.pkl", w.bytes}, {"arch/data/0", testing::floats_as_bytes({0, 1, 2, 3, 4, 5})}});
}

TEST(TorchCheckpoint, FindsTheStateDictUnderEachKnownKeyOrTheOneNamed) {
  const auto json_config = [](PickleWriter& w) { w.str(R"({"a": 1})"); };
  for (const char* key : kStateDictKeys) {
    const auto zip = keyed_checkpoint(key, json_config);
    const Checkpoint c = read_torch_checkpoint(zip.data(), zip.size(), "m.pt");
    ASSERT_EQ(c.tensors.size(), 1u) << key;
    EXPECT_EQ(c.tensors[0].name, "w") << key;
    EXPECT_EQ(c.config_json, R"({"a": 1})") << key;
  }
  const auto zip = keyed_checkpoint("weights", json_config);
  CheckpointOptions options;
  options.state_dict_key = "weights";
  EXPECT_EQ(read_torch_checkpoint(zip.data(), zip.size(), "m.pt", options).tensors.size(), 1u);
  options.state_dict_key = "missing";
  EXPECT_THAT(
      testing::format_error_of([&] { read_torch_checkpoint(zip.data(), zip.size(), "m.pt", options); }),
      HasSubstr("m.pt: has no top-level entry 'missing' (--state-dict-key); its entries are 'weights', 'config'"));
}

TEST(TorchCheckpoint, TakesAConfigurationStoredAsADict) {
  // {"input": {"width": 512, "ok": True, "scale": 0.25, "pair": (1, 2), "none": None}}
  const auto zip = keyed_checkpoint("state_dict", [](PickleWriter& w) {
    w.op('}').str("input").op('}').mark();
    w.str("width").integer(512).str("ok").op(0x88).str("pair").integer(1).integer(2).op(0x86).str("none").op('N');
    w.op('u').op('s');
  });
  const Checkpoint c = read_torch_checkpoint(zip.data(), zip.size(), "m.pt");
  ASSERT_TRUE(c.config_json.has_value());
  EXPECT_EQ(nlohmann::json::parse(*c.config_json),
            nlohmann::json::parse(R"({"input": {"width": 512, "ok": true, "pair": [1, 2], "none": null}})"));
  const auto tensor_in_config = keyed_checkpoint(
      "state_dict", [](PickleWriter& w) { w.op('}').str("x").tensor("FloatStorage", "0", 6, 0, {6}, {1}).op('s'); });
  EXPECT_THAT(torch_error(tensor_in_config), HasSubstr("the stored configuration holds a tensor"));
}

// A pickle's strings are bytes unchecked by the format; the configuration is written as JSON. Each
// case's verdict is checked against nlohmann::json's own writer, which throws on what it cannot write.
TEST(TorchCheckpoint, RejectsAConfigurationStringOrKeyThatIsNotUtf8) {
  const std::pair<std::string, bool> cases[] = {
      {"plain", true},
      {"\xc2\xb0 degrees", true},
      {"\xf0\x9f\x9a\x97", true},
      {"\x8b", false},             // a continuation byte alone
      {"\xc0\x80", false},         // an overlong NUL
      {"\xed\xa0\x80", false},     // a surrogate
      {"\xe2\x82", false},         // truncated
      {"\xf4\x90\x80\x80", false}  // above U+10FFFF
  };
  for (const auto& [text, valid] : cases) {
    bool json_writes = true;
    try {
      (void)nlohmann::json(text).dump();
    } catch (const nlohmann::json::type_error&) {
      json_writes = false;
    }
    ASSERT_EQ(json_writes, valid) << ::testing::PrintToString(text);
    const auto as_value =
        keyed_checkpoint("state_dict", [&](PickleWriter& w) { w.op('}').str("name").str(text).op('s'); });
    const auto as_key =
        keyed_checkpoint("state_dict", [&](PickleWriter& w) { w.op('}').str(text).integer(1).op('s'); });
    if (!valid) {
      EXPECT_THAT(torch_error(as_value), HasSubstr("the stored configuration holds a string of " +
                                                   std::to_string(text.size()) + " bytes that is not UTF-8"));
      EXPECT_THAT(torch_error(as_key), HasSubstr("the stored configuration has a key of " +
                                                 std::to_string(text.size()) + " bytes that is not UTF-8"));
    } else {
      EXPECT_EQ(nlohmann::json::parse(*read_torch_checkpoint(as_value.data(), as_value.size(), "m.pt").config_json),
                nlohmann::json({{"name", text}}));
      EXPECT_EQ(nlohmann::json::parse(*read_torch_checkpoint(as_key.data(), as_key.size(), "m.pt").config_json),
                nlohmann::json({{text, 1}}));
    }
  }
}

std::vector<std::uint8_t> safetensors_bytes(const nlohmann::json& header, const std::vector<std::uint8_t>& data) {
  const std::string text = header.dump();
  std::string file(8, '\0');
  const std::uint64_t n = text.size();
  std::memcpy(&file[0], &n, 8);
  file += text;
  file.append(data.begin(), data.end());
  return {file.begin(), file.end()};
}

std::string safetensors_error(const std::vector<std::uint8_t>& b) {
  return testing::format_error_of([&] { read_safetensors(b.data(), b.size(), "m.safetensors"); });
}

TEST(Safetensors, ReadsTensorsAndTheStoredConfig) {
  const nlohmann::json header = {{"a", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {0, 8}}}},
                                 {"__metadata__", {{"lasernet_config", "{}"}}}};
  const auto b = safetensors_bytes(header, testing::floats_as_bytes({1.5f, -3.0f}));
  const Checkpoint c = read_safetensors(b.data(), b.size(), "m.safetensors");
  ASSERT_EQ(c.tensors.size(), 1u);
  EXPECT_EQ(c.tensors[0].values, (std::vector<float>{1.5f, -3.0f}));
  EXPECT_EQ(c.config_json, "{}");
}

TEST(Safetensors, RejectsInconsistentHeaders) {
  const auto data = testing::floats_as_bytes({1.5f, -3.0f});
  EXPECT_THAT(
      safetensors_error(safetensors_bytes({{"a", {{"dtype", "F32"}, {"shape", {3}}, {"data_offsets", {0, 8}}}}}, data)),
      HasSubstr("tensor 'a': holds 8 bytes, shape [3] of float32 needs 12"));
  EXPECT_THAT(safetensors_error(
                  safetensors_bytes({{"a", {{"dtype", "F32"}, {"shape", {4}}, {"data_offsets", {0, 16}}}}}, data)),
              HasSubstr("fall outside the 8 data bytes"));
  EXPECT_THAT(
      safetensors_error(safetensors_bytes({{"a", {{"dtype", "C64"}, {"shape", {1}}, {"data_offsets", {0, 8}}}}}, data)),
      HasSubstr("dtype \"C64\" is not supported"));
  EXPECT_THAT(safetensors_error(safetensors_bytes(
                  {{"a", {{"dtype", "F32"}, {"shape", {1u << 31, 1u << 31}}, {"data_offsets", {0, 8}}}}}, data)),
              HasSubstr("is impossible"));
  // Two tensors over the same bytes: each direction of overlap, named with both extents.
  EXPECT_THAT(safetensors_error(safetensors_bytes({{"a", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {0, 8}}}},
                                                   {"b", {{"dtype", "F32"}, {"shape", {1}}, {"data_offsets", {4, 8}}}}},
                                                  data)),
              HasSubstr("tensor 'b': data_offsets [4, 8] overlap tensor 'a' at [0, 8]"));
  EXPECT_THAT(safetensors_error(safetensors_bytes({{"a", {{"dtype", "F32"}, {"shape", {1}}, {"data_offsets", {4, 8}}}},
                                                   {"b", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {0, 8}}}}},
                                                  data)),
              HasSubstr("tensor 'b': data_offsets [0, 8] overlap tensor 'a' at [4, 8]"));
  auto b = safetensors_bytes({{"a", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {0, 8}}}}}, data);
  b[0] = 0xFF;
  EXPECT_THAT(safetensors_error(b), HasSubstr("exceeds the file"));
}

}  // namespace
}  // namespace lasernet::convert
