// The batch-reduce GEMM convolution over u8 NHWC activations with AVX512-VNNI: vpdpbusd multiplies
// four u8 input channels by four s8 weights and adds the four products to an s32 accumulator, four
// times the work of one fp32 FMA per lane. The walk over rows, phases and taps is
// brgemm_driver.h's; this file has the tile. CMake compiles it with the AVX-512 and AVX512-VNNI
// flags; the implementation list runs it only where avx512_vnni is active.
//
// Channels 4i .. 4i + 3 of one pixel are one 32-bit broadcast, as the packed B holds weight
// quadruples: row i of a tap is [out channel][4] s8. A channel count that is not a multiple of 4
// ends with a partial quadruple whose missing bytes are zeros in the broadcast and in the weights.
//
// The reduction is exact (integers; |sum| < 2^31 for any in_c * taps below 66,000), so the only
// roundings are the epilogue's: the s32 sum to fp32, one FMA with the channel's scale and the bias,
// one FMA with the residual, and the output's quantization, the same operations
// reference::conv_nhwc_int8 performs.

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "brgemm_conv.h"
#include "brgemm_driver.h"

namespace lasernet::kernels::detail::avx512_vnni {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;

// 6 pixels x 4 vectors (64 channels): 24 accumulators and 4 B vectors of the 32 zmm registers, as
// in the fp32 and bf16 AVX-512 tiles; the A quadruple is a broadcast memory operand of vpdpbusd.
constexpr int kRows = 6;
constexpr int kVecs = 4;
constexpr Index kLanes = 16;
constexpr Index kQuadsPerLine = 16;  // channel quadruples in a 64-byte cache line

inline __m512i broadcast_quad(const std::uint8_t* a) {
  std::int32_t quad;
  std::memcpy(&quad, a, sizeof quad);
  return _mm512_set1_epi32(quad);
}

// The last, partial quadruple: `count` (1 to 3) channels, the rest zero.
inline __m512i broadcast_partial_quad(const std::uint8_t* a, Index count) {
  std::int32_t quad = 0;
  std::memcpy(&quad, a, static_cast<std::size_t>(count));
  return _mm512_set1_epi32(quad);
}

using Output = brgemm::Int8Output;
using brgemm::output_bytes;

// acc += the four-byte dot products of u8 `a` and s8 `b`, in place. GCC 12's _mm512_dpbusd_epi32
// does not keep the accumulator in its register: it copies it and, with 24 of them live, spills
// them to the stack on every step (docs/performance.md, "Figures behind choices in the code"). The asm ties the
// accumulator to its register.
inline void dot_accumulate(__m512i& acc, __m512i a, __m512i b) {
  asm("vpdpbusd %2, %1, %0" : "+v"(acc) : "v"(a), "v"(b));
}

// The zero-masking forms of the conversions: GCC 12's unmasked ones trip -Wmaybe-uninitialized
// inside its own header (as in the bf16 tile).
constexpr __mmask16 kAll = static_cast<__mmask16>(0xffff);
inline __m512 to_float(__m512i v) { return _mm512_maskz_cvtepi32_ps(kAll, v); }
inline __m512 clamp(__m512 v, __m512 lowest, __m512 highest) {
  return _mm512_maskz_min_ps(kAll, _mm512_maskz_max_ps(kAll, v, lowest), highest);
}

// One quadruple of one pixel against Vecs vectors of weights.
template <int Vecs>
inline void single_pixel_step(__m512i (&acc)[Vecs], const std::uint8_t* a, const float* b) {
  const __m512i av = broadcast_quad(a);
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) dot_accumulate(acc[v], av, _mm512_load_si512(b + v * kLanes));
}

template <int Rows, int Vecs, Output Out>
[[gnu::always_inline]] inline void tile(const std::uint8_t* a_base, const Index* a_offset, const float* const* b,
                                        int taps, Index k, Index a_step, void* c, Index c_step,
                                        const TileEpilogue<std::uint8_t>& e) {
  constexpr Index kOutBytes = output_bytes(Out);
  char* const out_bytes = static_cast<char*>(c);
  // The residual and the output are touched only after the whole reduction: fetching their lines
  // now hides a miss to memory behind it. A pixel's 64 u8 channels are one line.
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    if (e.residual != nullptr) __builtin_prefetch(e.residual + r * e.residual_step, 0, 3);
    __builtin_prefetch(out_bytes + r * c_step * kOutBytes, 1, 3);
    if constexpr (Out == Output::kF32) {
#pragma GCC unroll 4
      for (int v = 1; v < Vecs; ++v) __builtin_prefetch(out_bytes + (r * c_step + v * kLanes) * kOutBytes, 1, 3);
    }
  }
  __m512i acc[Rows][Vecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[r][v] = _mm512_setzero_si512();
  // The single-pixel tile's extra accumulator sets (see below); unused by the others.
  __m512i spare[2][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) spare[0][v] = spare[1][v] = _mm512_setzero_si512();
  const Index quads = k / 4, rest = k % 4;
  // The next tile's pixels at this tap are fetched one line per row ahead of their use, as in
  // the fp32 tile.
  for (int t = 0; t < taps; ++t) {
    const std::uint8_t* a = a_base + a_offset[t];
    const float* bp = b[t];
    for (Index i0 = 0; i0 < quads; i0 += kQuadsPerLine) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
      const Index end = i0 + kQuadsPerLine < quads ? i0 + kQuadsPerLine : quads;
      if constexpr (Rows == 1) {
        // One pixel (a padding edge's): Vecs chains alone would wait on vpdpbusd's latency, so
        // consecutive quadruples go to three sets of accumulators, summed at the end (exactly:
        // integers).
        Index i = i0;
        for (; i + 3 <= end; i += 3) {
          single_pixel_step<Vecs>(acc[0], a, bp);
          single_pixel_step<Vecs>(spare[0], a + 4, bp + Vecs * kLanes);
          single_pixel_step<Vecs>(spare[1], a + 8, bp + 2 * Vecs * kLanes);
          a += 12;
          bp += 3 * Vecs * kLanes;
        }
        for (; i < end; ++i) {
          single_pixel_step<Vecs>(acc[0], a, bp);
          a += 4;
          bp += Vecs * kLanes;
        }
        continue;
      }
      // Two bases (pixels 0 and 3) plus 0, 1 or 2 steps, as in the fp32 tile.
      const std::uint8_t* low = a;
      const std::uint8_t* high = Rows > 3 ? a + 3 * a_step : a;
      const Index step1 = a_step, step2 = 2 * a_step;
#pragma GCC unroll 2
      for (Index i = i0; i < end; ++i) {
        __m512i bv[Vecs];
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) bv[v] = _mm512_load_si512(bp + v * kLanes);
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) {
          const std::uint8_t* base = r < 3 ? low : high;
          const int within = r % 3;
          const __m512i av = broadcast_quad(within == 0 ? base : within == 1 ? base + step1 : base + step2);
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) dot_accumulate(acc[r][v], av, bv[v]);
        }
        low += 4;
        high += 4;
        bp += Vecs * kLanes;
      }
      a = low;
    }
    if (rest != 0) {
      __m512i bv[Vecs];
#pragma GCC unroll 4
      for (int v = 0; v < Vecs; ++v) bv[v] = _mm512_load_si512(bp + v * kLanes);
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) {
        const __m512i av = broadcast_partial_quad(a + r * a_step, rest);
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) dot_accumulate(acc[r][v], av, bv[v]);
      }
    }
  }
  if constexpr (Rows == 1) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[0][v] = _mm512_add_epi32(acc[0][v], _mm512_add_epi32(spare[0][v], spare[1][v]));
  }
  const __m512 zero = _mm512_setzero_ps();
  const __m512 lowest = _mm512_set1_ps(Out == Output::kS8 ? -128.0f : 0.0f);
  const __m512 highest = _mm512_set1_ps(Out == Output::kS8 ? 127.0f : 255.0f);
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    char* out = out_bytes + r * c_step * kOutBytes;
    const std::uint8_t* res = e.residual != nullptr ? e.residual + r * e.residual_step : nullptr;
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      // The last vector of a channel count that is not a whole number of vectors stores only its
      // valid lanes: the others belong to the next pixel or a neighbouring concatenation slice.
      const bool whole = v < Vecs - 1 || e.tail == kLanes;
      const __mmask16 mask = whole ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << e.tail) - 1);
      __m512 value = _mm512_fmadd_ps(to_float(acc[r][v]), _mm512_load_ps(e.scale + v * kLanes),
                                     _mm512_load_ps(e.bias + v * kLanes));
      if (res != nullptr) {
        const __m128i q = _mm_maskz_loadu_epi8(mask, res + v * kLanes);
        const __m512i wide =
            e.residual_signed ? _mm512_maskz_cvtepi8_epi32(kAll, q) : _mm512_maskz_cvtepu8_epi32(kAll, q);
        value = _mm512_fmadd_ps(to_float(wide), _mm512_load_ps(e.residual_scale + v * kLanes), value);
      }
      if (e.relu) value = _mm512_mask_mov_ps(value, _mm512_cmp_ps_mask(value, zero, _CMP_LT_OQ), zero);
      if constexpr (Out == Output::kF32) {
        float* dst = reinterpret_cast<float*>(out + v * kLanes * kOutBytes);
        if (whole) {
          _mm512_storeu_ps(dst, value);
        } else {
          _mm512_mask_storeu_ps(dst, mask, value);
        }
      } else {
        // As kernels::quantize: clamp (a NaN to the lowest), then round to nearest even; the
        // clamped value fits, so the truncating narrowing loses nothing.
        const __m512 clamped =
            clamp(_mm512_mul_ps(value, _mm512_load_ps(e.output_inverse_scale + v * kLanes)), lowest, highest);
        const __m512i rounded = _mm512_maskz_cvtps_epi32(kAll, clamped);
        _mm512_mask_cvtepi32_storeu_epi8(out + v * kLanes, mask, rounded);
      }
    }
  }
}

using TileFunction = brgemm::TileFunction<std::uint8_t>;

template <Output Out>
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr TileFunction function() {
    return &brgemm::grouped_tile<std::uint8_t, Rows, output_bytes(Out), &tile<Rows, Vecs, Out>>;
  }
};

// [vecs - 1][rows - 1], writing u8, s8 and fp32.
constexpr auto u8_tiles = brgemm::tile_table<Tiles<Output::kU8>, kRows, kVecs>();
constexpr auto s8_tiles = brgemm::tile_table<Tiles<Output::kS8>, kRows, kVecs>();
constexpr auto f32_tiles = brgemm::tile_table<Tiles<Output::kF32>, kRows, kVecs>();

struct Kernel {
  using Input = std::uint8_t;
  static constexpr int kRows = avx512_vnni::kRows;
  static constexpr int kVecs = avx512_vnni::kVecs;
  static constexpr Index kLanes = avx512_vnni::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = 4;
  static constexpr int kTapExtraRows = 0;
  static int rows(int) { return kRows; }
  static Index units(Index channels) { return (channels + 3) / 4; }
  // A merged run of kernel_w * in_c channels groups across taps only if every tap's channels fill
  // whole quadruples.
  static bool merges_columns(Index in_c) { return in_c % 4 == 0; }
  static TileFunction tile(int vecs, int rows, DType output) {
    const auto& table = output == DType::kU8 ? u8_tiles : output == DType::kS8 ? s8_tiles : f32_tiles;
    return table[vecs - 1][rows - 1];
  }
};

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
