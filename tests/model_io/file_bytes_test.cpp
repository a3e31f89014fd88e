#include "lasernet/model_io/file_bytes.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>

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

TEST(FileBytes, BoundsRegularFilesBySizeAndStreamsByTheCap) {
  const std::string path = ::testing::TempDir() + "/file_bytes_100.bin";
  std::ofstream(path, std::ios::binary) << std::string(100, 'x');
  EXPECT_EQ(read_file_bytes(path, 100).size(), 100u);
  EXPECT_THAT(error_of([&] { read_file_bytes(path, 99); }),
              HasSubstr("file_bytes_100.bin: is 100 bytes, more than the"));
  // /dev/zero has no size; it is read up to the limit and refused there, not to the end of memory.
  EXPECT_THAT(error_of([&] { read_file_bytes("/dev/zero", 1 << 20); }),
              HasSubstr("/dev/zero: is not a regular file and gives more than 1 MiB"));
  // A FIFO that nobody writes reads as empty, where a blocking open would hang.
  const std::string fifo = ::testing::TempDir() + "/file_bytes.fifo";
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(read_file_bytes(fifo).empty());
  EXPECT_THAT(error_of([&] { read_npy(fifo); }), HasSubstr("not a .npy file"));
}

}  // namespace
}  // namespace lasernet::model_io
