#include "lasernet/detector/lzf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

std::string unpack(const std::vector<std::uint8_t>& stream, std::size_t size) {
  std::vector<std::uint8_t> out(size);
  lzf_decompress(stream.data(), stream.size(), out.data(), out.size(), "test");
  return std::string(out.begin(), out.end());
}

std::string error_of(const std::vector<std::uint8_t>& stream, std::size_t size) {
  try {
    unpack(stream, size);
  } catch (const model_io::FormatError& e) {
    return e.what();
  }
  return "";
}

// Streams assembled by hand from liblzf's format: a control byte below 32 starts ctrl + 1 literal
// bytes; above, its top 3 bits are the length - 2 (7: one more length byte follows) and its low 5
// bits with the next byte are the distance - 1.
TEST(Lzf, LiteralsAndOverlappingBackReferences) {
  // "abc", then 6 bytes from 3 back: the reference overlaps what it writes.
  EXPECT_EQ(unpack({2, 'a', 'b', 'c', (6 - 2) << 5, 3 - 1}, 9), "abcabcabc");
  // One 'z', then 99 bytes from 1 back: length field 7, extended by 99 - 2 - 7 = 90.
  EXPECT_EQ(unpack({0, 'z', 7 << 5, 90, 0}, 100), std::string(100, 'z'));
  // A distance above 256 uses the control byte's low bits: 300 literal bytes, then 4 bytes from 300 back.
  std::vector<std::uint8_t> stream;
  std::string expected;
  for (int run = 0; run < 10; ++run) {
    stream.push_back(29);
    for (int i = 0; i < 30; ++i) {
      const char c = static_cast<char>('A' + (run * 30 + i) % 26);
      stream.push_back(static_cast<std::uint8_t>(c));
      expected += c;
    }
  }
  stream.insert(stream.end(), {static_cast<std::uint8_t>((4 - 2) << 5 | (299 >> 8)), 299 & 0xff});
  expected += expected.substr(0, 4);
  EXPECT_EQ(unpack(stream, 304), expected);
}

TEST(Lzf, CorruptStreamsAreErrorsNotOverruns) {
  EXPECT_THAT(error_of({5, 'a', 'b'}, 6), HasSubstr("at byte 0: a literal run of 6 bytes passes the end of the input"));
  EXPECT_THAT(error_of({2, 'a', 'b', 'c'}, 2), HasSubstr("literal run writes past the 2 bytes expected"));
  EXPECT_THAT(error_of({0, 'a', 1 << 5, 4}, 4),
              HasSubstr("at byte 2: a back-reference reaches 5 bytes behind the output's 1"));
  EXPECT_THAT(error_of({0, 'a', 7 << 5}, 4), HasSubstr("length byte is missing"));
  EXPECT_THAT(error_of({0, 'a', 1 << 5}, 4), HasSubstr("distance byte is missing"));
  EXPECT_THAT(error_of({0, 'a', 1 << 5, 0}, 3), HasSubstr("back-reference writes past the 3 bytes expected"));
  EXPECT_THAT(error_of({1, 'a', 'b'}, 5), HasSubstr("ends after 2 bytes of the 5 expected"));
}

}  // namespace
}  // namespace lasernet::detector
