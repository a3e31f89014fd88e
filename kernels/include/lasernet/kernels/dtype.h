#pragma once
// Element types of activations and packed weights, described by one table (dtype_traits) rather
// than by switches spread over the code, and the conversions (fp32 <-> bf16, fp32 <-> u8/s8 with a
// scale) every low-precision kernel and its reference share.

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace lasernet::kernels {

// u8 and s8 hold a quantized value q standing for scale * q, one scale per tensor (zero point 0):
// u8 for what a ReLU produced, s8 for what may be negative.
enum class DType : std::uint8_t { kF32, kBf16, kU8, kS8 };

struct DTypeTraits {
  const char* name;  // "f32", "bf16", "u8", "s8"
  std::size_t bytes;
  bool quantized;         // u8, s8: needs a scale
  float lowest, highest;  // the quantized range (u8: 0..255, s8: -128..127)
};

const DTypeTraits& dtype_traits(DType dtype);
inline const char* dtype_name(DType dtype) { return dtype_traits(dtype).name; }
inline std::size_t dtype_bytes(DType dtype) { return dtype_traits(dtype).bytes; }
inline bool dtype_quantized(DType dtype) { return dtype_traits(dtype).quantized; }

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

// The quantized value of `value` for a tensor of scale 1 / inverse_scale: value * inverse_scale
// clamped to [lowest, highest], then rounded to nearest even, which is what the int8 kernels do
// (vmaxps, vminps, vcvtps2dq; the clamp first keeps a huge value from the instruction's
// out-of-range result). Every quantizing kernel multiplies by the inverse rather than dividing by
// the scale, so that all of them, and the references, round the same product. NaN becomes the
// lowest value, as vmaxps(x, lowest) makes it. Inline and branch-free so that a loop of it
// vectorizes.
inline float quantize_clamped(float value, float inverse_scale, float lowest, float highest) {
  float x = value * inverse_scale;
  x = x > lowest ? x : lowest;
  x = x < highest ? x : highest;
  // Adding and removing 1.5 * 2^23 leaves no bits below the units: the sum is rounded to nearest
  // even (the default mode), exactly, for any |x| < 2^22.
  constexpr float kRounder = 12582912.0f;
  return (x + kRounder) - kRounder;
}

// Through int32: a float-to-unsigned conversion has no SSE2 instruction and keeps the loop scalar.
inline std::uint8_t quantize_u8(float value, float inverse_scale) {
  return static_cast<std::uint8_t>(static_cast<std::int32_t>(quantize_clamped(value, inverse_scale, 0.0f, 255.0f)));
}
inline std::int8_t quantize_s8(float value, float inverse_scale) {
  return static_cast<std::int8_t>(static_cast<std::int32_t>(quantize_clamped(value, inverse_scale, -128.0f, 127.0f)));
}

// The same for u8 or s8 by type.
inline float quantize(float value, float inverse_scale, DType type) {
  const DTypeTraits& t = dtype_traits(type);
  return quantize_clamped(value, inverse_scale, t.lowest, t.highest);
}

}  // namespace lasernet::kernels
