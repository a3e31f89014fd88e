#include "lasernet/model_io/crc32.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace lasernet::model_io {
namespace {

TEST(Crc32, MatchesTheStandardCheckValue) {
  // The CRC-32/ISO-HDLC catalogue check value of "123456789".
  const std::string check = "123456789";
  EXPECT_EQ(crc32(check.data(), check.size()), 0xCBF43926u);
  EXPECT_EQ(crc32(nullptr, 0), 0u);
}

TEST(Crc32, RunningChecksumEqualsOneShotAtEverySplit) {
  std::vector<unsigned char> data(100);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<unsigned char>(i * 37 + 11);
  const std::uint32_t whole = crc32(data.data(), data.size());
  for (std::size_t split = 0; split <= data.size(); ++split)
    EXPECT_EQ(crc32(data.data() + split, data.size() - split, crc32(data.data(), split)), whole) << split;
}

TEST(Crc32, SlicedPathAgreesWithBitwiseDefinition) {
  std::vector<unsigned char> data(1000);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<unsigned char>((i * i) ^ (i >> 3));
  std::uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char byte : data) {
    crc ^= byte;
    for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
  }
  EXPECT_EQ(crc32(data.data(), data.size()), ~crc);
}

}  // namespace
}  // namespace lasernet::model_io
