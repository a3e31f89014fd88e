#pragma once
// The epilogue of AArch64's int8 tiles (brgemm_u8s8_4x16_neon_dotprod.cpp's SDOT tile and
// brgemm_u8s8_4x24_neon_i8mm.cpp's USMMLA tile), one pixel at a time once its s32 sums are exact. The
// roundings are those of the x86 tile and reference::conv_nhwc_int8: the s32 sum to fp32, one FMA
// with the channel's scale and the bias, one FMA with the residual, and the output's quantization.
//
// Everything here has internal linkage: each includer is compiled with its own target flags
// (+dotprod, +i8mm), and a function the linker merged across them could carry one's instructions
// to a CPU that has only the other's features.

#include <arm_neon.h>

#include <cstdint>
#include <cstring>

#include "brgemm_driver.h"

namespace lasernet::kernels::detail::neon_int8 {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;

constexpr Index kLanes = 4;

using Output = brgemm::Int8Output;
using brgemm::output_bytes;

inline float32x4_t load_residual(const std::uint8_t* res, Index count, bool is_signed) {
  std::uint32_t word = 0;
  std::memcpy(&word, res, static_cast<std::size_t>(count));
  const uint8x8_t bytes = vreinterpret_u8_u32(vdup_n_u32(word));
  const int32x4_t wide = is_signed ? vmovl_s16(vget_low_s16(vmovl_s8(vreinterpret_s8_u8(bytes))))
                                   : vreinterpretq_s32_u32(vmovl_u16(vget_low_u16(vmovl_u8(bytes))));
  return vcvtq_f32_s32(wide);
}

// One pixel's Vecs x 4 channels: exact[v] are the s32 sums of channels 4v .. 4v + 3; out and res
// point at the pixel's first channel in the output and the residual (or null).
template <int Vecs, Output Out>
inline void store_pixel(const int32x4_t (&exact)[Vecs], char* out, const std::uint8_t* res,
                        const TileEpilogue<std::uint8_t>& e) {
  const float32x4_t zero = vdupq_n_f32(0.0f);
  const float32x4_t lowest = vdupq_n_f32(Out == Output::kS8 ? -128.0f : 0.0f);
  const float32x4_t highest = vdupq_n_f32(Out == Output::kS8 ? 127.0f : 255.0f);
#pragma GCC unroll 8
  for (int v = 0; v < Vecs; ++v) {
    // The last vector of a channel count that is not a whole number of vectors stores only its
    // valid lanes: the others belong to the next pixel or a neighbouring concatenation slice.
    const Index valid = v < Vecs - 1 ? kLanes : e.tail;
    float32x4_t value =
        vfmaq_f32(vld1q_f32(e.bias + v * kLanes), vcvtq_f32_s32(exact[v]), vld1q_f32(e.scale + v * kLanes));
    if (res != nullptr)
      value = vfmaq_f32(value, load_residual(res + v * kLanes, valid, e.residual_signed),
                        vld1q_f32(e.residual_scale + v * kLanes));
    // NaN stays NaN, as in PyTorch.
    if (e.relu) value = vbslq_f32(vcltq_f32(value, zero), zero, value);
    if constexpr (Out == Output::kF32) {
      float* dst = reinterpret_cast<float*>(out) + v * kLanes;
      if (valid == kLanes) {
        vst1q_f32(dst, value);
      } else {
        alignas(16) float lanes[kLanes];
        vst1q_f32(lanes, value);
        std::memcpy(dst, lanes, static_cast<std::size_t>(valid) * sizeof(float));
      }
    } else {
      // As kernels::quantize: clamp (a NaN to the lowest: FMAXNM returns the number), then
      // round to nearest even; the clamped value fits, so the narrowing loses nothing.
      const float32x4_t clamped =
          vminq_f32(vmaxnmq_f32(vmulq_f32(value, vld1q_f32(e.output_inverse_scale + v * kLanes)), lowest), highest);
      const int16x4_t narrow = vmovn_s32(vcvtnq_s32_f32(clamped));
      const int8x8_t bytes = Out == Output::kS8 ? vqmovn_s16(vcombine_s16(narrow, narrow))
                                                : vreinterpret_s8_u8(vqmovun_s16(vcombine_s16(narrow, narrow)));
      std::uint32_t word = vget_lane_u32(vreinterpret_u32_s8(bytes), 0);
      std::memcpy(out + v * kLanes, &word, static_cast<std::size_t>(valid));
    }
  }
}

}  // namespace
}  // namespace lasernet::kernels::detail::neon_int8
