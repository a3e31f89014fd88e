#include "lasernet/model_io/file_bytes.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <fstream>

#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/npy.h"

namespace lasernet::model_io {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::function<void()>& read) {
  try {
    read();
  } catch (const FormatError& e) {
    return e.what();
  }
  return "";
}

TEST(FileBytes, ReadsAFileWholeAndNamesWhatIsWrong) {
  const std::string dir = ::testing::TempDir() + "/file_bytes_dir.npy";
  std::filesystem::create_directories(dir);
  const std::string path = ::testing::TempDir() + "/file_bytes.bin";
  std::ofstream(path, std::ios::binary) << std::string("ab\0cd", 5);
  EXPECT_EQ(read_file_bytes(path), (std::vector<std::uint8_t>{'a', 'b', 0, 'c', 'd'}));
  EXPECT_THAT(error_of([&] { read_file_bytes(dir); }), HasSubstr("file_bytes_dir.npy: is a directory, not a file"));
  // The readers built on it say the same instead of libstdc++'s "basic_filebuf::underflow".
  EXPECT_THAT(error_of([&] { read_npy(dir); }), HasSubstr("is a directory"));
  EXPECT_THAT(error_of([&] { read_file_bytes(dir + "/missing"); }), HasSubstr("missing: cannot open"));
}

}  // namespace
}  // namespace lasernet::model_io
