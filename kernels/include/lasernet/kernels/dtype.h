#pragma once
// Element types of activations and packed weights, described by one table (dtype_traits) rather
// than by switches spread over the code, and the fp32 <-> bf16 conversions every bf16 kernel and
// its reference share.

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace lasernet::kernels {

enum class DType : std::uint8_t { kF32, kBf16 };

struct DTypeTraits {
  const char* name;  // "f32", "bf16"
  std::size_t bytes;
};

const DTypeTraits& dtype_traits(DType dtype);
inline const char* dtype_name(DType dtype) { return dtype_traits(dtype).name; }
inline std::size_t dtype_bytes(DType dtype) { return dtype_traits(dtype).bytes; }

// bfloat16: the high half of an IEEE binary32.
using Bf16 = std::uint16_t;

inline float bf16_to_float(Bf16 value) {
  const std::uint32_t bits = static_cast<std::uint32_t>(value) << 16;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

// Round to nearest, ties to even, as vcvtneps2bf16 does, including its two departures from plain
// IEEE rounding: a NaN stays a NaN (made quiet) and a denormal input becomes a zero of its sign.
// Matching the instruction bit for bit lets the references check the kernels' conversions exactly.
inline Bf16 float_to_bf16(float value) {
  std::uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  if ((bits & 0x7f800000u) == 0) return static_cast<Bf16>((bits >> 16) & 0x8000u);
  if ((bits & 0x7fffffffu) > 0x7f800000u) return static_cast<Bf16>((bits >> 16) | 0x0040u);
  bits += 0x7fffu + ((bits >> 16) & 1u);
  return static_cast<Bf16>(bits >> 16);
}

// The nearest bf16 value, as a float.
inline float round_to_bf16(float value) { return bf16_to_float(float_to_bf16(value)); }

}  // namespace lasernet::kernels
