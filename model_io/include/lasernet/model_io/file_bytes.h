#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::model_io {

// The whole file. Throws FormatError naming the path when it cannot be opened, is a directory or
// fails part-way (a bare std::ifstream reports a directory as "basic_filebuf::underflow error").
std::vector<std::uint8_t> read_file_bytes(const std::string& path);

}  // namespace lasernet::model_io
