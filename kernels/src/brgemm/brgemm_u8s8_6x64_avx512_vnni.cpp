// The batch-reduce GEMM convolution over u8 NHWC activations with AVX512-VNNI: vpdpbusd multiplies
// four u8 input channels by four s8 weights and adds the four products to an s32 accumulator, four
// times the work of one fp32 FMA per lane. The tile is avx512_dot_tile.h's, the walk over rows,
// phases and taps brgemm_driver.h's; this file has what is int8 about them. CMake compiles it with
// the AVX-512 and AVX512-VNNI flags; the implementation list runs it only where avx512_vnni is
// active.
//
// Channels 4i .. 4i + 3 of one pixel are one 32-bit broadcast, as the packed B holds weight
// quadruples: row i of a tap is [out channel][4] s8.
//
// The reduction is exact (integers; |sum| < 2^31 for any in_c * taps below 66,000), so the only
// roundings are the epilogue's: the s32 sum to fp32, one FMA with the channel's scale and the bias,
// one FMA with the residual, and the output's quantization, the same operations
// reference::conv_nhwc_int8 performs.

#include <immintrin.h>

#include <cstdint>

#include "avx512_dot_tile.h"
#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "conv/conv_variant.h"

namespace lasernet::kernels::detail::avx512_vnni {
namespace {

using avx512_dot::kLanes;
using brgemm::Index;
using brgemm::TileEpilogue;

// The zero-masking forms of the conversions: GCC 12's unmasked ones trip -Wmaybe-uninitialized
// inside its own header (as in the bf16 tile).
constexpr __mmask16 kAll = static_cast<__mmask16>(0xffff);
inline __m512 to_float(__m512i v) { return _mm512_maskz_cvtepi32_ps(kAll, v); }
inline __m512 clamp(__m512 v, __m512 lowest, __m512 highest) {
  return _mm512_maskz_min_ps(kAll, _mm512_maskz_max_ps(kAll, v, lowest), highest);
}

struct Int8Dot {
  using Input = std::uint8_t;
  using Accumulator = __m512i;
  static constexpr Index kGroup = 4;
  static constexpr int kChannelParameters = 4;
  static constexpr DType kNarrowOutput = DType::kU8;
  static constexpr DType kSignedOutput = DType::kS8;

  static Accumulator zero() { return _mm512_setzero_si512(); }
  static Accumulator add(Accumulator x, Accumulator y) { return _mm512_add_epi32(x, y); }
  // GCC 12's _mm512_dpbusd_epi32 does not keep the accumulator in its register: it copies it and,
  // with 24 of them live, spills them to the stack on every step (docs/performance.md, "Figures
  // behind choices in the code"). The asm ties the accumulator to its register.
  static void accumulate(Accumulator& acc, __m512i a, __m512i b) {
    asm("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(a), "v"(b));
  }
  static __m512 value(Accumulator acc, int v, const TileEpilogue<std::uint8_t>& e) {
    return _mm512_fmadd_ps(to_float(acc), _mm512_load_ps(e.scale + v * kLanes), _mm512_load_ps(e.bias + v * kLanes));
  }
  static __m512 add_residual(__m512 value, const std::uint8_t* res, __mmask16 mask, bool, int v,
                             const TileEpilogue<std::uint8_t>& e) {
    const __m128i q = _mm_maskz_loadu_epi8(mask, res);
    const __m512i wide = e.residual_signed ? _mm512_maskz_cvtepi8_epi32(kAll, q) : _mm512_maskz_cvtepu8_epi32(kAll, q);
    return _mm512_fmadd_ps(to_float(wide), _mm512_load_ps(e.residual_scale + v * kLanes), value);
  }
  // As kernels::quantize: clamp (a NaN to the lowest), then round to nearest even; the clamped
  // value fits, so the truncating narrowing loses nothing.
  template <DType Out>
  static void store(__m512 value, char* dst, __mmask16 mask, bool, int v, const TileEpilogue<std::uint8_t>& e) {
    const __m512 lowest = _mm512_set1_ps(Out == DType::kS8 ? -128.0f : 0.0f);
    const __m512 highest = _mm512_set1_ps(Out == DType::kS8 ? 127.0f : 255.0f);
    const __m512 clamped =
        clamp(_mm512_mul_ps(value, _mm512_load_ps(e.output_inverse_scale + v * kLanes)), lowest, highest);
    _mm512_mask_cvtepi32_storeu_epi8(dst, mask, _mm512_maskz_cvtps_epi32(kAll, clamped));
  }
};

using Kernel = avx512_dot::Kernel<Int8Dot>;

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, const float* channel_scale,
                 const float* residual_scale, const float* output_scale, float* packed) {
  brgemm::pack_int8<Kernel>(p, weight, bias, channel_scale, residual_scale, output_scale, packed);
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::avx512_vnni

LASERNET_BRGEMM_VARIANT(brgemm_u8s8_6x64_avx512_vnni, DType::kU8, kAvx512Features | kFeatureAvx512Vnni, avx512_vnni)
