// The batch-reduce GEMM convolution over bf16 NHWC activations with AArch64's FEAT_BF16: BFMMLA,
// 2 pixels x 4 channels against 2 output channels x 4 channels per instruction into a 2 x 2 block
// of fp32 accumulators (neon_mmla_tile.h has the tile), 16 multiply-adds an instruction where
// BFDOT by element does 8, at BFDOT's issue rate on Neoverse N2. CMake compiles this file with
// +bf16; the implementation list runs it only where the CPU reports bf16 (FEAT_BF16 has BFMMLA).
//
// BFMMLA does not round as fp32 FMAs would: without FEAT_EBF16, Arm specifies for it BFDOT's
// non-IEEE steps (products summed with round-to-odd, denormals flushed, as vdpbf16ps flushes them
// too). The difference is an ulp or two of fp32 per step, far inside the bf16 tolerance the tests
// hold every bf16 kernel to.

#include <arm_neon.h>

#include <cstdint>
#include <cstring>

#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "conv/conv_variant.h"
#include "neon_mmla_tile.h"

namespace lasernet::kernels::detail::neon_bf16 {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;
constexpr Index kLanes = mmla::kLanes;

inline float32x4_t bf16_to_f32(uint16x4_t h) { return vreinterpretq_f32_u32(vshll_n_u16(h, 16)); }

// kernels::float_to_bf16, four lanes: round to nearest even, a NaN made quiet, a denormal to a
// zero of its sign, so the tile writes what the reference does bit for bit (BFCVT flushes
// nothing unless FPCR.FZ is set).
inline uint16x4_t f32_to_bf16(float32x4_t value) {
  const uint32x4_t bits = vreinterpretq_u32_f32(value);
  const uint32x4_t high = vshrq_n_u32(bits, 16);
  const uint32x4_t rounded =
      vshrq_n_u32(vaddq_u32(bits, vaddq_u32(vdupq_n_u32(0x7fffu), vandq_u32(high, vdupq_n_u32(1u)))), 16);
  const uint32x4_t is_nan = vcgtq_u32(vandq_u32(bits, vdupq_n_u32(0x7fffffffu)), vdupq_n_u32(0x7f800000u));
  const uint32x4_t is_denormal = vceqq_u32(vandq_u32(bits, vdupq_n_u32(0x7f800000u)), vdupq_n_u32(0));
  uint32x4_t result = vbslq_u32(is_denormal, vandq_u32(high, vdupq_n_u32(0x8000u)), rounded);
  result = vbslq_u32(is_nan, vorrq_u32(high, vdupq_n_u32(0x0040u)), result);
  return vmovn_u32(result);
}

enum class Output { kBf16, kF32 };

struct Bf16Ops {
  using Input = Bf16;
  using Accumulator = float32x4_t;
  using Output = neon_bf16::Output;
  static constexpr Index kGroup = 4;
  static constexpr int kOutputs = 2;
  static constexpr int kChannelParameters = 1;
  static constexpr Index output_bytes(Output out) { return out == Output::kBf16 ? 2 : 4; }
  static Output output_of(DType d) { return d == DType::kBf16 ? Output::kBf16 : Output::kF32; }
  static float32x4_t zero() { return vdupq_n_f32(0.0f); }
  static float32x4_t mmla(float32x4_t acc, uint8x16_t pixels, uint8x16_t weights) {
    return vbfmmlaq_f32(acc, vreinterpretq_bf16_u8(pixels), vreinterpretq_bf16_u8(weights));
  }
  // Channels 0 .. 3 of pixel `half` of a pair from the accumulators of channel pairs (0, 1) and (2, 3).
  static float32x4_t pixel(float32x4_t pair01, float32x4_t pair23, int half) {
    const uint64x2_t x = vreinterpretq_u64_f32(pair01), y = vreinterpretq_u64_f32(pair23);
    return vreinterpretq_f32_u64(half == 0 ? vzip1q_u64(x, y) : vzip2q_u64(x, y));
  }
  // One pixel's Vecs x 4 channels: the bias, the residual, the ReLU, then bf16 or fp32.
  template <int Vecs, Output Out>
  static void store(const float32x4_t (&sums)[Vecs], char* out, const Bf16* res, const TileEpilogue<Bf16>& e) {
    const float32x4_t zero = vdupq_n_f32(0.0f);
#pragma GCC unroll 8
    for (int v = 0; v < Vecs; ++v) {
      // The last vector of a channel count that is not a whole number of vectors stores only its
      // valid lanes: the others belong to the next pixel or a neighbouring concatenation slice.
      const bool whole = v < Vecs - 1 || e.tail == kLanes;
      float32x4_t value = vaddq_f32(sums[v], vld1q_f32(e.bias + v * kLanes));
      if (res != nullptr) {
        uint16x4_t h;
        if (whole) {
          h = vld1_u16(res + v * kLanes);
        } else {
          alignas(8) Bf16 lanes[kLanes] = {};
          std::memcpy(lanes, res + v * kLanes, static_cast<std::size_t>(e.tail) * sizeof(Bf16));
          h = vld1_u16(lanes);
        }
        value = vaddq_f32(value, bf16_to_f32(h));
      }
      // NaN stays NaN, as in PyTorch.
      if (e.relu) value = vbslq_f32(vcltq_f32(value, zero), zero, value);
      if constexpr (Out == Output::kBf16) {
        const uint16x4_t h = f32_to_bf16(value);
        Bf16* dst = reinterpret_cast<Bf16*>(out) + v * kLanes;
        if (whole) {
          vst1_u16(dst, h);
        } else {
          alignas(8) Bf16 lanes[kLanes];
          vst1_u16(lanes, h);
          std::memcpy(dst, lanes, static_cast<std::size_t>(e.tail) * sizeof(Bf16));
        }
      } else {
        float* dst = reinterpret_cast<float*>(out) + v * kLanes;
        if (whole) {
          vst1q_f32(dst, value);
        } else {
          alignas(16) float lanes[kLanes];
          vst1q_f32(lanes, value);
          std::memcpy(dst, lanes, static_cast<std::size_t>(e.tail) * sizeof(float));
        }
      }
    }
  }
  static void store_weight(char* at, float w) {
    const Bf16 h = float_to_bf16(w);
    std::memcpy(at, &h, sizeof h);
  }
};

using Kernel = mmla::Kernel<Bf16Ops>;

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  mmla::pack<Bf16Ops>(p, weight, bias, packed);
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::neon_bf16

LASERNET_BRGEMM_VARIANT(brgemm_bf16_4x24_neon_bf16, DType::kBf16, kNeonFeatures | kFeatureBf16, neon_bf16)
