#include "lasernet/model_io/npy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>

#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {
namespace {

using ::testing::HasSubstr;

std::vector<std::uint8_t> npy_bytes(const std::string& header, std::size_t data_bytes) {
  std::string h = header;
  h.append((64 - (10 + h.size() + 1) % 64) % 64, ' ');
  h += '\n';
  std::string file = "\x93NUMPY";
  file += '\x01';
  file += '\x00';
  file += static_cast<char>(h.size() & 0xFF);
  file += static_cast<char>(h.size() >> 8);
  file += h;
  std::vector<std::uint8_t> b(file.begin(), file.end());
  b.resize(b.size() + data_bytes, 0);
  return b;
}

std::string error_of(const std::vector<std::uint8_t>& b) {
  try {
    parse_npy(b.data(), b.size(), "x.npy");
  } catch (const FormatError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Npy, WriteThenReadRoundTrips) {
  const std::string path = ::testing::TempDir() + "/a.npy";
  const std::vector<float> values = {1.5f, -2.0f, 3.25f, 0.0f, 7.0f, -1e-30f};
  write_npy(path, {1, 2, 3}, values.data());
  const NpyArray a = read_npy(path);
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{1, 2, 3}));
  EXPECT_EQ(a.data, values);
  write_npy(path, {6}, values.data());
  EXPECT_EQ(read_npy(path).shape, (std::vector<std::int64_t>{6}));
  // Data starts 64-byte aligned, as NumPy writes it.
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ((raw.size() - 6 * sizeof(float)) % 64, 0u);
}

TEST(Npy, ReadsFloat64AsFloat32) {
  auto b = npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", 16);
  const double v[2] = {0.5, -4.0};
  std::memcpy(b.data() + b.size() - 16, v, 16);
  const NpyArray a = parse_npy(b.data(), b.size(), "x.npy");
  EXPECT_EQ(a.data, (std::vector<float>{0.5f, -4.0f}));
}

// Found by fuzz_npy: an empty array used to memcpy from a null destination (undefined behaviour).
TEST(Npy, ReadsAnEmptyArray) {
  const auto b = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (0, 4), }", 0);
  const NpyArray a = parse_npy(b.data(), b.size(), "x.npy");
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{0, 4}));
  EXPECT_TRUE(a.data.empty());
}

TEST(Npy, RejectsWhatItCannotRead) {
  EXPECT_THAT(error_of({1, 2, 3}), HasSubstr("not a .npy file"));
  EXPECT_THAT(error_of(npy_bytes("{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }", 8)),
              HasSubstr("dtype '<i4' is not supported"));
  EXPECT_THAT(error_of(npy_bytes("{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }", 8)),
              HasSubstr("Fortran order"));
  EXPECT_THAT(error_of(npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 20)),
              HasSubstr("data is 20 bytes, its shape needs 24 (truncated)"));
  EXPECT_THAT(error_of(npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999, 99999999999), }", 8)),
              HasSubstr("more data than the file"));
  EXPECT_THAT(error_of(npy_bytes("{'descr': '<f4', 'fortran_order': False, }", 8)), HasSubstr("no 'shape' entry"));
}

}  // namespace
}  // namespace lasernet::model_io
