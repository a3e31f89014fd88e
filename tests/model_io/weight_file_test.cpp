#include "lasernet/model_io/weight_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>

#include "lasernet/model_io/crc32.h"
#include "lasernet/model_io/format_error.h"
#include "model_io_test_support.h"

namespace lasernet::model_io {
namespace {

using ::testing::HasSubstr;

struct Fixture {
  std::string config = testing::tiny_config_json();
  testing::RandomParameters params{config};
  std::vector<std::uint8_t> bytes = serialize_weight_file(config, params.tensors);
};

std::string error_of(const std::vector<std::uint8_t>& bytes) {
  try {
    WeightFile::from_bytes(bytes.data(), bytes.size(), "w.lnw");
  } catch (const FormatError& e) {
    return e.what();
  }
  return "no error";
}

std::uint64_t u64_at(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint64_t v;
  std::memcpy(&v, b.data() + at, 8);
  return v;
}

template <typename T>
void patch(std::vector<std::uint8_t>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof(T));
}

// End of the tensor names: where the metadata checksum stops.
std::uint64_t names_end_of(const std::vector<std::uint8_t>& b) {
  const std::uint64_t table = u64_at(b, 40), count = u64_at(b, 48);
  std::uint64_t names_end = table + 80 * count;
  for (std::uint64_t i = 0; i < count; ++i) {
    std::uint32_t len;
    std::memcpy(&len, b.data() + table + 80 * i, 4);
    names_end += len;
  }
  return names_end;
}

// Recomputes the metadata checksum over the clean file's metadata extent after a deliberate edit,
// so the test reaches the field check behind the checksum.
void reseal(std::vector<std::uint8_t>& b, std::uint64_t names_end) {
  std::uint32_t crc = crc32(b.data(), 56);
  crc = crc32(b.data() + 64, names_end - 64, crc);
  patch<std::uint32_t>(b, 56, crc);
}

TEST(WeightFile, RoundTripsEveryTensorBitExactAndAligned) {
  Fixture f;
  const WeightFile w = WeightFile::from_bytes(f.bytes.data(), f.bytes.size(), "w.lnw");
  ASSERT_EQ(w.tensors().size(), f.params.tensors.size());
  for (const TensorToWrite& t : f.params.tensors) {
    const TensorView& v = w.tensor(t.name);
    EXPECT_EQ(v.shape, t.shape);
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v.data) % 64, 0u) << t.name;
    EXPECT_EQ(std::memcmp(v.data, t.data, sizeof(float) * static_cast<std::size_t>(v.numel())), 0) << t.name;
  }
  EXPECT_EQ(w.config().json, f.config);
  EXPECT_THAT(

      [&] {
        try {
          w.tensor("head.nothing");
        } catch (const FormatError& e) {
          return std::string(e.what());
        }
        return std::string();
      }(),
      HasSubstr("tensor 'head.nothing' is missing"));
}

TEST(WeightFile, OpensAMemoryMappedFile) {
  Fixture f;
  const std::string path = ::testing::TempDir() + "/roundtrip.lnw";
  write_weight_file(path, f.config, f.params.tensors);
  const WeightFile w = WeightFile::open(path);
  EXPECT_EQ(w.size_bytes(), f.bytes.size());
  EXPECT_EQ(std::memcmp(w.tensor("head.bias").data, f.params.tensors.back().data, 44 * sizeof(float)), 0);
  std::remove(path.c_str());
  EXPECT_THAT(
      [&] {
        try {
          WeightFile::open(path);
        } catch (const FormatError& e) {
          return std::string(e.what());
        }
        return std::string();
      }(),
      HasSubstr("roundtrip.lnw: cannot open"));
}

TEST(WeightFile, EveryTruncationIsRejected) {
  Fixture f;
  // Every length through the header, config, table and names, then a stride through the data.
  for (std::size_t len = 0; len < f.bytes.size(); len += len < 4096 ? 1 : 61) {
    const std::vector<std::uint8_t> cut(f.bytes.begin(), f.bytes.begin() + static_cast<std::ptrdiff_t>(len));
    EXPECT_NE(error_of(cut), "no error") << "truncated to " << len;
  }
  EXPECT_THAT(error_of({f.bytes.begin(), f.bytes.begin() + 40}), HasSubstr("shorter than the 64-byte header"));
  EXPECT_THAT(error_of({f.bytes.begin(), f.bytes.end() - 1}), HasSubstr("(truncated)"));
}

TEST(WeightFile, EveryFlippedByteIsRejectedOrHarmless) {
  Fixture f;
  const WeightFile clean = WeightFile::from_bytes(f.bytes.data(), f.bytes.size(), "clean");
  int rejected = 0;
  for (std::size_t at = 0; at < f.bytes.size(); at += at < 4096 ? 1 : 7) {
    std::vector<std::uint8_t> bad = f.bytes;
    bad[at] ^= 0x20;
    try {
      const WeightFile w = WeightFile::from_bytes(bad.data(), bad.size(), "bad");
      // Only alignment padding between tensors is outside every checksum; flipping it must leave
      // everything the engine reads unchanged.
      for (const TensorView& t : clean.tensors())
        ASSERT_EQ(std::memcmp(w.tensor(t.name).data, t.data, sizeof(float) * static_cast<std::size_t>(t.numel())), 0)
            << "flip at " << at << " changed " << t.name;
    } catch (const FormatError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);
  std::vector<std::uint8_t> bad = f.bytes;
  bad[bad.size() - 2] ^= 1;
  EXPECT_THAT(error_of(bad), HasSubstr("tensor 'head.bias': data checksum mismatch"));
  bad = f.bytes;
  bad[70] ^= 1;
  EXPECT_THAT(error_of(bad), HasSubstr("metadata checksum mismatch"));
}

TEST(WeightFile, NonFiniteWeightsAreRefusedByTheWriterAndTheReader) {
  // A NaN weight used to convert silently and make every detection vanish.
  Fixture f;
  f.params.storage.back()[1] = std::numeric_limits<float>::quiet_NaN();
  const std::string last = f.params.tensors.back().name;
  const std::string count = std::to_string(f.params.storage.back().size());
  try {
    serialize_weight_file(f.config, f.params.tensors);
    ADD_FAILURE() << "a NaN weight was written";
  } catch (const FormatError& e) {
    EXPECT_THAT(e.what(),
                HasSubstr("tensor '" + last + "' element 1 (of " + count + ") is NaN: weights must be finite"));
  }
  // A file written elsewhere, its checksums intact: the reader refuses it by name too.
  Fixture clean;
  std::vector<std::uint8_t> b = clean.bytes;
  const std::uint64_t table = u64_at(b, 40), entries = u64_at(b, 48);
  const std::size_t entry = static_cast<std::size_t>(table + 80 * (entries - 1));
  const std::uint64_t data_at = u64_at(b, entry + 48), bytes = u64_at(b, entry + 56);
  patch<float>(b, static_cast<std::size_t>(data_at) + 4, -std::numeric_limits<float>::infinity());
  patch<std::uint32_t>(b, entry + 12, crc32(b.data() + data_at, bytes));
  reseal(b, names_end_of(b));
  EXPECT_THAT(error_of(b), HasSubstr("element 1 (of " + count + ") is -inf: weights must be finite"));
}

TEST(WeightFile, HeaderFieldErrorsNameTheField) {
  Fixture f;
  auto b = f.bytes;
  b[0] = 'X';
  EXPECT_THAT(error_of(b), HasSubstr("not a lasernet weight file"));
  b = f.bytes;
  patch<std::uint32_t>(b, 8, 9);
  EXPECT_THAT(error_of(b), HasSubstr("header field version is 9, expected 1"));
  b = f.bytes;
  patch<std::uint32_t>(b, 12, __builtin_bswap32(kEndianMarker));
  EXPECT_THAT(error_of(b), HasSubstr("other byte order"));
  b = f.bytes;
  patch<std::uint64_t>(b, 48, std::uint64_t{1} << 62);
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("header field tensor_count is 4611686018427387904"));
  b = f.bytes;
  patch<std::uint64_t>(b, 32, ~std::uint64_t{0} - 10);
  EXPECT_THAT(error_of(b), HasSubstr("header field config_bytes"));
}

TEST(WeightFile, TableEntryErrorsNameTheTensor) {
  Fixture f;
  const std::size_t entry0 = u64_at(f.bytes, 40);
  const std::string first = f.params.tensors[0].name;
  auto b = f.bytes;
  patch<std::uint64_t>(b, entry0 + 16, std::uint64_t{1} << 61);  // dims[0]
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("tensor '" + first + "': dimension 0 is 2305843009213693952"));
  b = f.bytes;
  patch<std::uint32_t>(b, entry0 + 4, 7);
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("tensor '" + first + "': dtype code 7"));
  b = f.bytes;
  patch<std::uint64_t>(b, entry0 + 48, u64_at(b, entry0 + 48) + 4);
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("is not 64-byte aligned"));
  b = f.bytes;
  patch<std::uint64_t>(b, entry0 + 56, 12);
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("byte_length is 12"));
  b = f.bytes;
  patch<std::uint64_t>(b, entry0 + 80 + 48, u64_at(b, entry0 + 48));  // entry 1 reuses entry 0's data
  reseal(b, names_end_of(f.bytes));
  EXPECT_THAT(error_of(b), HasSubstr("overlaps what precedes it"));
}

TEST(WeightFile, ActivationScalesRoundTripInAVersion2FileAndTheirAbsenceKeepsVersion1) {
  Fixture f;
  EXPECT_EQ(f.bytes[8], 1) << "a file without scales is version 1, as before version 2 existed";
  const std::vector<ActivationScale> scales = {{"block.conv1+bn1+relu", QuantizedType::kU8, {0.0125f, 2.0f, 1e-7f}},
                                               {"block.skip_conv+skip_bn", QuantizedType::kS8, {3.5e-3f}}};
  const std::vector<std::uint8_t> b = serialize_weight_file(f.config, f.params.tensors, scales);
  EXPECT_EQ(b[8], 2);
  const WeightFile w = WeightFile::from_bytes(b.data(), b.size(), "w.lnw");
  ASSERT_EQ(w.activation_scales().size(), 2u);
  for (std::size_t i = 0; i < scales.size(); ++i) {
    EXPECT_EQ(w.activation_scales()[i].value, scales[i].value);
    EXPECT_EQ(w.activation_scales()[i].type, scales[i].type);
    EXPECT_EQ(w.activation_scales()[i].scales, scales[i].scales);
  }
  // The records are not parameters: the tensors are the same set as without them.
  EXPECT_EQ(w.tensors().size(), f.params.tensors.size());
}

TEST(WeightFile, ScalesThatAreZeroNegativeNanOrInfiniteAreRefusedByTheWriterAndTheReader) {
  Fixture f;
  for (float bad : {0.0f, -0.5f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    const std::vector<ActivationScale> scales = {{"x+relu", QuantizedType::kU8, {1.0f, bad}}};
    try {
      serialize_weight_file(f.config, f.params.tensors, scales);
      ADD_FAILURE() << "scale " << bad << " was written";
    } catch (const FormatError& e) {
      EXPECT_THAT(e.what(), HasSubstr("activation scale 'x+relu' element 1 (of 2) is "));
      EXPECT_THAT(e.what(), HasSubstr("a scale must be finite and positive"));
    }
    // Written elsewhere, checksums intact: the reader refuses it too.
    std::vector<std::uint8_t> b =
        serialize_weight_file(f.config, f.params.tensors, {{"x+relu", QuantizedType::kU8, {1.0f, 1.0f}}});
    const std::uint64_t table = u64_at(b, 40), entries = u64_at(b, 48);
    const std::size_t entry = static_cast<std::size_t>(table + 80 * (entries - 1));
    const std::uint64_t data_at = u64_at(b, entry + 48);
    patch<float>(b, static_cast<std::size_t>(data_at) + 4, bad);
    patch<std::uint32_t>(b, entry + 12, crc32(b.data() + data_at, 8));
    reseal(b, names_end_of(b));
    EXPECT_THAT(error_of(b), HasSubstr("activation scale 'x+relu' element 1 (of 2) is "));
  }
  EXPECT_THROW(serialize_weight_file(f.config, f.params.tensors,
                                     {{"x", QuantizedType::kU8, {1.0f}}, {"x", QuantizedType::kS8, {2.0f}}}),
               FormatError);
  EXPECT_THROW(serialize_weight_file(f.config, f.params.tensors, {{"x", QuantizedType::kU8, {}}}), FormatError);
}

TEST(WeightFile, AScaleRecordInAVersion1FileOrOfTheWrongShapeIsRefusedByName) {
  Fixture f;
  std::vector<std::uint8_t> b =
      serialize_weight_file(f.config, f.params.tensors, {{"x+relu", QuantizedType::kU8, {1.0f}}});
  const std::uint64_t table = u64_at(b, 40), entries = u64_at(b, 48);
  const std::size_t entry = static_cast<std::size_t>(table + 80 * (entries - 1));
  auto v1 = b;
  patch<std::uint32_t>(v1, 8, 1);
  reseal(v1, names_end_of(v1));
  EXPECT_THAT(error_of(v1),
              HasSubstr("activation scale 'x+relu': dtype code 3 (an activation scale) needs format version 2"));
  auto shaped = b;
  patch<std::uint32_t>(shaped, entry + 8, 0);  // rank 0: no dims, 1 element, 4 bytes
  patch<std::uint64_t>(shaped, entry + 16, 0);
  reseal(shaped, names_end_of(shaped));
  EXPECT_THAT(error_of(shaped), HasSubstr("activation scale 'x+relu': shape [], expected [channels] or [1]"));
}

TEST(WeightFile, WriterChecksTensorsAgainstTheConfig) {
  Fixture f;
  auto error_writing = [&](std::vector<TensorToWrite> tensors) {
    try {
      serialize_weight_file(f.config, tensors);
    } catch (const FormatError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  auto tensors = f.params.tensors;
  tensors.pop_back();
  EXPECT_THAT(error_writing(tensors), HasSubstr("tensor 'head.bias' is missing"));
  tensors = f.params.tensors;
  tensors.push_back(tensors.front());
  EXPECT_THAT(error_writing(tensors), HasSubstr("appears twice"));
  tensors = f.params.tensors;
  tensors.push_back({"extra.weight", {1}, tensors.front().data});
  EXPECT_THAT(error_writing(tensors), HasSubstr("'extra.weight' is not a parameter"));
  tensors = f.params.tensors;
  tensors.back().shape = {43};
  EXPECT_THAT(error_writing(tensors), HasSubstr("'head.bias' has shape [43], the model configuration implies [44]"));
}

}  // namespace
}  // namespace lasernet::model_io
