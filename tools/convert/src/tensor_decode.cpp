#include "tensor_decode.h"

#include <cstring>

namespace lasernet::convert {

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = (h & 0x8000u) << 16;
  const std::uint32_t exponent = (h >> 10) & 0x1Fu;
  std::uint32_t mantissa = h & 0x3FFu;
  std::uint32_t bits;
  if (exponent == 0x1F) {
    bits = sign | 0x7F800000u | (mantissa << 13);
  } else if (exponent != 0) {
    bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
  } else if (mantissa == 0) {
    bits = sign;
  } else {  // subnormal: normalise
    int e = -1;
    do {
      ++e;
      mantissa <<= 1;
    } while ((mantissa & 0x400u) == 0);
    bits = sign | (static_cast<std::uint32_t>(112 - e) << 23) | ((mantissa & 0x3FFu) << 13);
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

namespace {

float element(const std::uint8_t* p, const std::string& dtype) {
  if (dtype == "float32") {
    float f;
    std::memcpy(&f, p, 4);
    return f;
  }
  if (dtype == "float64") {
    double d;
    std::memcpy(&d, p, 8);
    return static_cast<float>(d);
  }
  std::uint16_t h;
  std::memcpy(&h, p, 2);
  if (dtype == "float16") return half_to_float(h);
  const std::uint32_t bits = std::uint32_t{h} << 16;  // bfloat16 is the top half of a float32
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

}  // namespace

std::size_t dtype_bytes(const std::string& dtype) {
  if (dtype == "float64" || dtype == "int64") return 8;
  if (dtype == "float32" || dtype == "int32") return 4;
  if (dtype == "float16" || dtype == "bfloat16" || dtype == "int16") return 2;
  if (dtype == "int8" || dtype == "uint8" || dtype == "bool") return 1;
  return 0;
}

bool dtype_is_floating(const std::string& dtype) {
  return dtype == "float32" || dtype == "float64" || dtype == "float16" || dtype == "bfloat16";
}

void decode_strided(const std::uint8_t* data, const std::string& dtype, std::int64_t offset,
                    const std::vector<std::int64_t>& shape, const std::vector<std::int64_t>& stride,
                    std::vector<float>& out) {
  std::int64_t count = 1;
  for (std::int64_t d : shape) count *= d;
  out.resize(static_cast<std::size_t>(count));
  const std::size_t width = dtype_bytes(dtype);
  std::vector<std::int64_t> index(shape.size(), 0);
  for (std::int64_t i = 0; i < count; ++i) {
    std::int64_t at = offset;
    for (std::size_t d = 0; d < shape.size(); ++d) at += index[d] * stride[d];
    out[static_cast<std::size_t>(i)] = element(data + static_cast<std::size_t>(at) * width, dtype);
    for (std::size_t d = shape.size(); d-- > 0;) {
      if (++index[d] < shape[d]) break;
      index[d] = 0;
    }
  }
}

}  // namespace lasernet::convert
