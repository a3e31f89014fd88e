#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::convert {

// The one table of element types the converter reads, under each name the formats give them.
struct DtypeInfo {
  const char* name;  // "float32", as CheckpointTensor::dtype holds it
  std::size_t bytes;
  bool floating;
  const char* safetensors;    // "F32"
  const char* torch_storage;  // "torch.FloatStorage"
};
// Null when unknown.
const DtypeInfo* dtype_named(const std::string& name);
const DtypeInfo* dtype_of_safetensors(const std::string& code);
const DtypeInfo* dtype_of_torch_storage(const std::string& global);

float half_to_float(std::uint16_t h);
// Bytes per element of a dtype name, 0 when unknown.
std::size_t dtype_bytes(const std::string& dtype);
bool dtype_is_floating(const std::string& dtype);
// Converts `count` little-endian elements of a floating dtype to float32, gathering element i of
// a strided view from `data[offset + sum(index_d * stride_d)]`.
void decode_strided(const std::uint8_t* data, const std::string& dtype, std::int64_t offset,
                    const std::vector<std::int64_t>& shape, const std::vector<std::int64_t>& stride,
                    std::vector<float>& out);

}  // namespace lasernet::convert
