#include "lasernet/model_io/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

namespace lasernet::model_io {
namespace {

namespace fs = std::filesystem;

class AtomicFile : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = fs::temp_directory_path() / ("lasernet-atomic-" + std::to_string(::getpid()) + "-" +
                                           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(folder_);
    fs::create_directories(folder_);
  }
  void TearDown() override { fs::remove_all(folder_); }

  std::string path(const std::string& name) const { return (folder_ / name).string(); }
  static std::string contents(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  std::size_t entries() const { return static_cast<std::size_t>(std::distance(fs::directory_iterator(folder_), {})); }

  // This host's name as write_file_atomically spells it in a temporary's name.
  static std::string host() {
    char name[256] = {};
    ::gethostname(name, sizeof(name) - 1);
    std::string token(name);
    for (char& c : token)
      if (c == '.' || c == '/') c = '_';
    return token;
  }

  fs::path folder_;
};

TEST_F(AtomicFile, WritesTheWholeContentAndLeavesNoTemporary) {
  write_file_atomically(path("out.json"), std::string("{\"detections\": []}\n"));
  EXPECT_EQ(contents(path("out.json")), "{\"detections\": []}\n");
  EXPECT_EQ(entries(), 1u);
  write_file_atomically(path("out.json"), std::string("replaced"));
  EXPECT_EQ(contents(path("out.json")), "replaced");
  EXPECT_EQ(entries(), 1u);
}

TEST_F(AtomicFile, AFailedWriteNamesThePathAndKeepsTheOldFile) {
  write_file_atomically(path("kept.txt"), std::string("old"));
  // The temporary cannot be created in a folder that does not exist.
  try {
    write_file_atomically(path("missing/new.txt"), std::string("x"));
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path("missing/new.txt") + ": cannot create"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_file_atomically(folder_.string(), std::string("x")), std::runtime_error);
  EXPECT_EQ(contents(path("kept.txt")), "old");
  EXPECT_EQ(entries(), 1u);
}

TEST_F(AtomicFile, KeepsTheModeOfTheFileItReplaces) {
  write_file_atomically(path("mode.txt"), std::string("a"));
  ASSERT_EQ(::chmod(path("mode.txt").c_str(), 0640), 0);
  write_file_atomically(path("mode.txt"), std::string("b"));
  struct stat st {};
  ASSERT_EQ(::stat(path("mode.txt").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640u);
}

TEST_F(AtomicFile, FollowsASymbolicLinkAndKeepsIt) {
  write_file_atomically(path("target.txt"), std::string("before"));
  fs::create_symlink("target.txt", path("link.txt"));
  write_file_atomically(path("link.txt"), std::string("after"));
  EXPECT_TRUE(fs::is_symlink(path("link.txt")));
  EXPECT_EQ(contents(path("target.txt")), "after");
}

TEST_F(AtomicFile, WritesADeviceInPlace) {
  write_file_atomically("/dev/null", std::string("discarded"));
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  try {
    write_file_atomically("/dev/full", std::string("no room"));
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full: write failed: No space left on device"), std::string::npos)
        << e.what();
  }
}

TEST_F(AtomicFile, RecognisesItsTemporaryNames) {
  EXPECT_TRUE(is_temporary_file_name(".000001.json.host.123.0.partial"));
  EXPECT_FALSE(is_temporary_file_name("000001.json"));
  EXPECT_FALSE(is_temporary_file_name("000001.json.partial"));  // not hidden: a user's own file
  EXPECT_FALSE(is_temporary_file_name(".partial"));
}

TEST_F(AtomicFile, RemovesOnlyTheTemporariesOfWritersThatEnded) {
  // A pid that has ended: a child reaped.
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  ASSERT_EQ(::waitpid(child, nullptr, 0), child);
  const std::string ended = "." + std::string("a.json.") + host() + "." + std::to_string(child) + ".0.partial";
  const std::string mine = ".b.json." + host() + "." + std::to_string(::getpid()) + ".0.partial";
  const std::string elsewhere = ".c.json.another_host." + std::to_string(child) + ".0.partial";
  for (const std::string& name : {ended, mine, elsewhere, std::string("d.json")}) std::ofstream(path(name)) << "x";
  EXPECT_EQ(remove_stale_temporary_files(folder_.string()), 1u);
  EXPECT_FALSE(fs::exists(path(ended)));
  EXPECT_TRUE(fs::exists(path(mine)));
  EXPECT_TRUE(fs::exists(path(elsewhere)));
  EXPECT_TRUE(fs::exists(path("d.json")));
}

}  // namespace
}  // namespace lasernet::model_io
