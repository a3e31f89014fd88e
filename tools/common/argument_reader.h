#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

namespace lasernet::tools {

// Walks a command line of "--name value" options (and of value-less flags), so every tool reports
// a missing value, an unknown option and a malformed number the same way, naming the option.
class ArgumentReader {
 public:
  ArgumentReader(int argc, char** argv, std::initializer_list<const char*> flags = {})
      : args_(argv + 1, argv + argc), flags_(flags) {}

  // Moves to the next option and reads its value; false once all are read. --help, -h and the
  // flags take no value. An option at the end with no value is reported when its value is asked
  // for, so that an unknown last option is reported as unknown (reject()), not as needing a value.
  bool next() {
    if (position_ >= args_.size()) return false;
    name_ = args_[position_++];
    value_.clear();
    value_missing_ = false;
    if (help() || is_flag()) return true;
    if (position_ >= args_.size())
      value_missing_ = true;
    else
      value_ = args_[position_++];
    return true;
  }

  bool help() const { return name_ == "--help" || name_ == "-h"; }
  bool is(const char* name) const { return name_ == name; }
  const std::string& name() const { return name_; }
  const std::string& value() const {
    if (value_missing_) throw std::invalid_argument("'" + name_ + "' needs a value");
    return value_;
  }

  int as_int() const {
    return parse<int>("an integer", [](const std::string& s, std::size_t* end) { return std::stoi(s, end); });
  }
  int as_positive_int() const {
    const int v = as_int();
    if (v < 1) throw malformed("a positive integer");
    return v;
  }
  std::uint64_t as_u64() const {
    if (!value().empty() && value_[0] == '-') throw malformed("a non-negative integer");
    return parse<std::uint64_t>("a non-negative integer",
                                [](const std::string& s, std::size_t* end) { return std::stoull(s, end); });
  }
  double as_double() const {
    return parse<double>("a number", [](const std::string& s, std::size_t* end) { return std::stod(s, end); });
  }

  double as_positive_double() const {
    const double v = as_double();
    if (!(v > 0.0) || !std::isfinite(v)) throw malformed("a positive number");
    return v;
  }

  [[noreturn]] void reject() const { throw std::invalid_argument("unknown argument '" + name_ + "'"); }

 private:
  bool is_flag() const {
    for (const char* f : flags_)
      if (name_ == f) return true;
    return false;
  }

  std::invalid_argument malformed(const char* expected) const {
    return std::invalid_argument(name_ + ": expected " + expected + ", found '" + value_ + "'");
  }

  template <typename T, typename Parse>
  T parse(const char* expected, Parse parse_prefix) const {
    std::size_t end = 0;
    T v{};
    const std::string& text = value();
    try {
      v = parse_prefix(text, &end);
    } catch (const std::exception&) {  // std::sto* say only "stoi" or "stod"
      throw malformed(expected);
    }
    if (end != value_.size()) throw malformed(expected);
    return v;
  }

  std::vector<std::string> args_;
  std::vector<const char*> flags_;
  std::size_t position_ = 0;
  std::string name_, value_;
  bool value_missing_ = false;
};

}  // namespace lasernet::tools
