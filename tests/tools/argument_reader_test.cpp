#include "argument_reader.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace lasernet::tools {
namespace {

// Owns the strings of a command line and hands out the argv a tool's main would see.
struct CommandLine {
  explicit CommandLine(std::vector<std::string> words) : words_(std::move(words)) {
    for (std::string& w : words_) argv_.push_back(w.data());
  }
  int argc() { return static_cast<int>(argv_.size()); }
  char** argv() { return argv_.data(); }

 private:
  std::vector<std::string> words_;
  std::vector<char*> argv_;
};

std::string error_of(std::vector<std::string> words, void (*use)(ArgumentReader&)) {
  CommandLine line(std::move(words));
  ArgumentReader reader(line.argc(), line.argv(), {"--flag"});
  try {
    while (reader.next()) use(reader);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(ArgumentReader, ReadsOptionsFlagsAndHelpInOrder) {
  CommandLine line({"tool", "--out", "dir", "--flag", "--sweeps", "12", "-h"});
  ArgumentReader reader(line.argc(), line.argv(), {"--flag"});
  ASSERT_TRUE(reader.next());
  EXPECT_TRUE(reader.is("--out"));
  EXPECT_EQ(reader.value(), "dir");
  ASSERT_TRUE(reader.next());
  EXPECT_TRUE(reader.is("--flag"));
  EXPECT_EQ(reader.value(), "");
  ASSERT_TRUE(reader.next());
  EXPECT_EQ(reader.as_int(), 12);
  ASSERT_TRUE(reader.next());
  EXPECT_TRUE(reader.help());
  EXPECT_FALSE(reader.next());
}

TEST(ArgumentReader, ErrorsNameTheOptionAndWhatWasFound) {
  const auto as_int = [](ArgumentReader& r) { r.as_int(); };
  const auto as_positive_int = [](ArgumentReader& r) { r.as_positive_int(); };
  const auto as_u64 = [](ArgumentReader& r) { r.as_u64(); };
  const auto as_double = [](ArgumentReader& r) { r.as_double(); };
  const auto reject = [](ArgumentReader& r) { r.reject(); };
  EXPECT_EQ(error_of({"tool", "--sweeps"}, as_int), "'--sweeps' needs a value");
  EXPECT_EQ(error_of({"tool", "--sweeps", "12x"}, as_int), "--sweeps: expected an integer, found '12x'");
  EXPECT_EQ(error_of({"tool", "--sweeps", "99999999999"}, as_int),
            "--sweeps: expected an integer, found '99999999999'");
  EXPECT_EQ(error_of({"tool", "--threads", "0"}, as_positive_int), "--threads: expected a positive integer, found '0'");
  EXPECT_EQ(error_of({"tool", "--threads", "1"}, as_positive_int), "");
  EXPECT_EQ(error_of({"tool", "--seed", "-3"}, as_u64), "--seed: expected a non-negative integer, found '-3'");
  EXPECT_EQ(error_of({"tool", "--rate", ""}, as_double), "--rate: expected a number, found ''");
  EXPECT_EQ(error_of({"tool", "--rate", "0.5"}, as_double), "");
  EXPECT_EQ(error_of({"tool", "--bogus", "1"}, reject), "unknown argument '--bogus'");
}

}  // namespace
}  // namespace lasernet::tools
