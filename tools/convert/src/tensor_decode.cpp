#include "tensor_decode.h"

#include <cstring>

namespace lasernet::convert {
namespace {

constexpr DtypeInfo kDtypes[] = {
    {"float32", 4, true, "F32", "torch.FloatStorage"}, {"float64", 8, true, "F64", "torch.DoubleStorage"},
    {"float16", 2, true, "F16", "torch.HalfStorage"},  {"bfloat16", 2, true, "BF16", "torch.BFloat16Storage"},
    {"int64", 8, false, "I64", "torch.LongStorage"},   {"int32", 4, false, "I32", "torch.IntStorage"},
    {"int16", 2, false, "I16", "torch.ShortStorage"},  {"int8", 1, false, "I8", "torch.CharStorage"},
    {"uint8", 1, false, "U8", "torch.ByteStorage"},    {"bool", 1, false, "BOOL", "torch.BoolStorage"}};

template <typename Key>
const DtypeInfo* find_dtype(const std::string& value, Key key) {
  for (const DtypeInfo& d : kDtypes)
    if (value == d.*key) return &d;
  return nullptr;
}

}  // namespace

const DtypeInfo* dtype_named(const std::string& name) { return find_dtype(name, &DtypeInfo::name); }
const DtypeInfo* dtype_of_safetensors(const std::string& code) { return find_dtype(code, &DtypeInfo::safetensors); }
const DtypeInfo* dtype_of_torch_storage(const std::string& global) {
  return find_dtype(global, &DtypeInfo::torch_storage);
}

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
  const DtypeInfo* d = dtype_named(dtype);
  return d == nullptr ? 0 : d->bytes;
}

bool dtype_is_floating(const std::string& dtype) {
  const DtypeInfo* d = dtype_named(dtype);
  return d != nullptr && d->floating;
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
