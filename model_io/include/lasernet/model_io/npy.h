#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::model_io {

// A NumPy .npy array converted to float32, C order.
struct NpyArray {
  std::vector<std::int64_t> shape;
  std::vector<float> data;
};

// Reads format versions 1-3, little-endian float32 or float64 (converted), C order. Anything else
// (Fortran order, other dtypes, truncated data, a malformed header) throws FormatError naming it.
NpyArray read_npy(const std::string& path);
NpyArray parse_npy(const std::uint8_t* bytes, std::size_t size, const std::string& source);
// Writes format 1.0, '<f4', C order.
void write_npy(const std::string& path, const std::vector<std::int64_t>& shape, const float* data);

}  // namespace lasernet::model_io
