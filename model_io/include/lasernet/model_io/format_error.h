#pragma once

#include <stdexcept>
#include <string>

namespace lasernet::model_io {

// Every rejection of a file or configuration: the message names the file, the field or tensor, and
// what was expected against what was found.
class FormatError : public std::runtime_error {
 public:
  explicit FormatError(const std::string& message) : std::runtime_error(message) {}
};

// A resource a reader needed was not there (memory, chiefly); the message names what was being read
// and how much was asked for.
class ResourceError : public std::runtime_error {
 public:
  explicit ResourceError(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace lasernet::model_io
