#include "lasernet/model_io/file_bytes.h"

#include <filesystem>
#include <fstream>
#include <ios>
#include <iterator>
#include <system_error>

#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {

std::vector<std::uint8_t> read_file_bytes(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw FormatError(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FormatError(path + ": cannot open");
  // Read as a stream rather than by size, so pipes and /dev/stdin work too.
  try {
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  } catch (const std::ios_base::failure& e) {
    throw FormatError(path + ": read failed: " + e.what());
  }
}

}  // namespace lasernet::model_io
