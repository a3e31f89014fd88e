#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "folder_run.h"

namespace lasernet::tools {
namespace {

TEST(Shard, ParsesIndexOverCount) {
  const Shard s = parse_shard("2/5");
  EXPECT_EQ(s.index, 2u);
  EXPECT_EQ(s.count, 5u);
  for (const char* bad : {"5/5", "1", "-1/3", "1/0", "a/3", "1/3/4", "1/9999999", ""})
    EXPECT_THROW(parse_shard(bad), std::invalid_argument) << bad;
}

TEST(Shard, EveryNameInExactlyOneShard) {
  for (std::uint32_t count = 1; count <= 7; ++count) {
    for (int i = 0; i < 300; ++i) {
      const std::string name = std::to_string(100000 + i) + ".bin";
      int owners = 0;
      for (std::uint32_t index = 0; index < count; ++index) owners += in_shard(name, {index, count}) ? 1 : 0;
      EXPECT_EQ(owners, 1) << name << " over " << count;
    }
  }
}

TEST(Shard, TheHashIsFnv1aOfTheName) {
  // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (its published test vector), which is 0 modulo 4 and 1 modulo 3.
  EXPECT_TRUE(in_shard("a", {0, 4}));
  EXPECT_TRUE(in_shard("a", {1, 3}));
}

TEST(OutputIsComplete, JsonMustParseAsADetectionList) {
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("lasernet-complete-" + std::to_string(::getpid()));
  std::filesystem::create_directories(folder);
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream((folder / name).string()) << text;
    return (folder / name).string();
  };
  EXPECT_TRUE(output_is_complete(write("whole.json", "{\"detections\": [], \"calibrated\": true}\n"), true));
  EXPECT_FALSE(output_is_complete(write("cut.json", "{\"detections\": [{\"class\": \"veh"), true));
  EXPECT_FALSE(output_is_complete(write("empty.json", ""), true));
  EXPECT_FALSE(output_is_complete(write("other.json", "[1, 2]"), true));
  EXPECT_TRUE(output_is_complete(write("none.txt", ""), false));  // a KITTI file of no detections
  EXPECT_FALSE(output_is_complete((folder / "absent.json").string(), true));
  EXPECT_FALSE(output_is_complete(folder.string(), false));
  std::filesystem::remove_all(folder);
}

TEST(Progress, StatesCountsRateAndTimeLeft) {
  EXPECT_EQ(progress_line(0, 10, 0, 0.0), "0/10 sweeps");
  EXPECT_EQ(progress_line(5, 10, 1, 2.0), "5/10 sweeps (1 failed), 2.50 sweeps/s, 2 s left");
  EXPECT_EQ(progress_line(10, 10, 0, 4.0), "10/10 sweeps, 2.50 sweeps/s");
  EXPECT_EQ(format_duration(59.4), "59 s");
  EXPECT_EQ(format_duration(185), "3 min 05 s");
  EXPECT_EQ(format_duration(3720), "1 h 02 min");
}

}  // namespace
}  // namespace lasernet::tools
