// The batch-reduce GEMM convolution over bf16 NHWC activations with AVX512-BF16: vdpbf16ps
// multiplies pairs of bf16 input channels by pairs of bf16 weights and adds both products to fp32
// accumulators. The walk over rows, phases and taps is brgemm_driver.h's; this file has the tile.
// xsimd 8 has no bf16 type, so the tile is written in intrinsics. CMake compiles it with the
// AVX-512 and AVX512-BF16 flags; the implementation list runs it only where avx512_bf16 is active.
//
// A pair of channels (2i, 2i + 1) of one pixel is one 32-bit broadcast, lower half channel 2i, as
// the packed B holds weight pairs: row i of a tap is [out channel][2] bf16. An odd channel count's
// last channel is a pair with a zero upper half (its weights' upper halves are packed as zeros).

#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "brgemm_conv.h"
#include "brgemm_driver.h"

namespace lasernet::kernels::detail::avx512_bf16 {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;

// 6 pixels x 4 vectors (64 channels): 24 accumulators and 4 B vectors of the 32 zmm registers, as
// in the fp32 AVX-512 tile; the A pair is a broadcast memory operand of vdpbf16ps.
constexpr int kRows = 6;
constexpr int kVecs = 4;
constexpr Index kLanes = 16;
constexpr Index kPairsPerLine = 16;  // channel pairs in a 64-byte cache line

inline __m512i broadcast_pair(const Bf16* a) {
  std::int32_t pair;
  std::memcpy(&pair, a, sizeof pair);
  return _mm512_set1_epi32(pair);
}

// The zero-masking forms: GCC 12's unmasked ones trip -Wmaybe-uninitialized inside its own header.
inline __m512 bf16_to_f32(__m256i h) {
  const __mmask16 all = static_cast<__mmask16>(0xffff);
  return _mm512_castsi512_ps(_mm512_maskz_slli_epi32(all, _mm512_maskz_cvtepu16_epi32(all, h), 16));
}

// One channel pair of one pixel against Vecs vectors of weight pairs.
template <int Vecs>
inline void single_pixel_step(__m512 (&acc)[Vecs], const Bf16* a, const float* b) {
  const __m512bh av = (__m512bh)broadcast_pair(a);
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) acc[v] = _mm512_dpbf16_ps(acc[v], av, (__m512bh)_mm512_load_si512(b + v * kLanes));
}

constexpr Index output_bytes(bool output_bf16) { return output_bf16 ? 2 : 4; }

template <int Rows, int Vecs, bool OutputBf16>
[[gnu::always_inline]] inline void tile(const Bf16* a_base, const Index* a_offset, const float* const* b, int taps,
                                        Index k, Index a_step, void* c, Index c_step, const TileEpilogue<Bf16>& e) {
  constexpr Index kOutBytes = output_bytes(OutputBf16);
  char* const out_bytes = static_cast<char*>(c);
  // The residual and the output are touched only after the whole reduction: fetching their lines
  // now hides a miss to memory behind it.
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; v += 2) {
      if (e.residual != nullptr) __builtin_prefetch(e.residual + r * e.residual_step + v * kLanes, 0, 3);
      __builtin_prefetch(out_bytes + (r * c_step + v * kLanes) * kOutBytes, 1, 3);
      if (!OutputBf16) __builtin_prefetch(out_bytes + (r * c_step + (v + 1) * kLanes) * kOutBytes, 1, 3);
    }
  }
  __m512 acc[Rows][Vecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[r][v] = _mm512_setzero_ps();
  // The single-pixel tile's extra accumulator sets (see below); unused by the others.
  __m512 spare[2][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) spare[0][v] = spare[1][v] = _mm512_setzero_ps();
  const Index pairs = k / 2;
  const bool odd = (k & 1) != 0;
  // The next tile's pixels at this tap are fetched one line per row ahead of their use, as in
  // the fp32 tile.
  for (int t = 0; t < taps; ++t) {
    const Bf16* a = a_base + a_offset[t];
    const float* bp = b[t];
    for (Index i0 = 0; i0 < pairs; i0 += kPairsPerLine) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
      const Index end = i0 + kPairsPerLine < pairs ? i0 + kPairsPerLine : pairs;
      if constexpr (Rows == 1) {
        // One pixel (a padding edge's): Vecs chains alone would wait on vdpbf16ps's latency, so
        // consecutive pairs go to three sets of accumulators, summed at the end (a fixed order,
        // so the result is the same for any thread count).
        Index i = i0;
        for (; i + 3 <= end; i += 3) {
          single_pixel_step<Vecs>(acc[0], a, bp);
          single_pixel_step<Vecs>(spare[0], a + 2, bp + Vecs * kLanes);
          single_pixel_step<Vecs>(spare[1], a + 4, bp + 2 * Vecs * kLanes);
          a += 6;
          bp += 3 * Vecs * kLanes;
        }
        for (; i < end; ++i) {
          single_pixel_step<Vecs>(acc[0], a, bp);
          a += 2;
          bp += Vecs * kLanes;
        }
        continue;
      }
      // Two bases (pixels 0 and 3) plus 0, 1 or 2 steps, as in the fp32 tile.
      const Bf16* low = a;
      const Bf16* high = Rows > 3 ? a + 3 * a_step : a;
      const Index step1 = a_step, step2 = 2 * a_step;
#pragma GCC unroll 2
      for (Index i = i0; i < end; ++i) {
        __m512bh bv[Vecs];
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) bv[v] = (__m512bh)_mm512_load_si512(bp + v * kLanes);
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) {
          const Bf16* base = r < 3 ? low : high;
          const int within = r % 3;
          const __m512bh av = (__m512bh)broadcast_pair(within == 0 ? base : within == 1 ? base + step1 : base + step2);
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) acc[r][v] = _mm512_dpbf16_ps(acc[r][v], av, bv[v]);
        }
        low += 2;
        high += 2;
        bp += Vecs * kLanes;
      }
      a = low;
    }
    if (odd) {
      __m512bh bv[Vecs];
#pragma GCC unroll 4
      for (int v = 0; v < Vecs; ++v) bv[v] = (__m512bh)_mm512_load_si512(bp + v * kLanes);
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) {
        const __m512bh av = (__m512bh)_mm512_set1_epi32(a[r * a_step]);
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) acc[r][v] = _mm512_dpbf16_ps(acc[r][v], av, bv[v]);
      }
    }
  }
  if constexpr (Rows == 1) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[0][v] = _mm512_add_ps(acc[0][v], _mm512_add_ps(spare[0][v], spare[1][v]));
  }
  const __m512 zero = _mm512_setzero_ps();
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    char* out = out_bytes + r * c_step * kOutBytes;
    const Bf16* res = e.residual != nullptr ? e.residual + r * e.residual_step : nullptr;
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      // The last vector of a channel count that is not a whole number of vectors stores only its
      // valid lanes: the others belong to the next pixel or a neighbouring concatenation slice.
      const bool whole = v < Vecs - 1 || e.tail == kLanes;
      const __mmask16 mask = whole ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << e.tail) - 1);
      __m512 value = _mm512_add_ps(acc[r][v], _mm512_load_ps(e.bias + v * kLanes));
      if (res != nullptr) {
        const __m256i h = whole ? _mm256_loadu_si256(reinterpret_cast<const __m256i*>(res + v * kLanes))
                                : _mm256_maskz_loadu_epi16(mask, res + v * kLanes);
        value = _mm512_add_ps(value, bf16_to_f32(h));
      }
      // NaN stays NaN, as in PyTorch.
      if (e.relu) value = _mm512_mask_mov_ps(value, _mm512_cmp_ps_mask(value, zero, _CMP_LT_OQ), zero);
      if constexpr (OutputBf16) {
        const __m256i h = (__m256i)_mm512_cvtneps_pbh(value);
        void* dst = out + v * kLanes * kOutBytes;
        if (whole) {
          _mm256_storeu_si256(static_cast<__m256i*>(dst), h);
        } else {
          _mm256_mask_storeu_epi16(dst, mask, h);
        }
      } else {
        float* dst = reinterpret_cast<float*>(out + v * kLanes * kOutBytes);
        if (whole) {
          _mm512_storeu_ps(dst, value);
        } else {
          _mm512_mask_storeu_ps(dst, mask, value);
        }
      }
    }
  }
}

using TileFunction = brgemm::TileFunction<Bf16>;

template <bool OutputBf16>
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr TileFunction function() {
    return &brgemm::grouped_tile<Bf16, Rows, output_bytes(OutputBf16), &tile<Rows, Vecs, OutputBf16>>;
  }
};

// [vecs - 1][rows - 1], writing bf16 and fp32.
constexpr auto bf16_tiles = brgemm::tile_table<Tiles<true>, kRows, kVecs>();
constexpr auto f32_tiles = brgemm::tile_table<Tiles<false>, kRows, kVecs>();

struct Kernel {
  using Input = Bf16;
  static constexpr int kRows = avx512_bf16::kRows;
  static constexpr int kVecs = avx512_bf16::kVecs;
  static constexpr Index kLanes = avx512_bf16::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = 1;
  static constexpr int kTapExtraRows = 0;
  static int rows(int) { return kRows; }
  static Index units(Index channels) { return (channels + 1) / 2; }
  // A merged run of kernel_w * in_c channels pairs across taps only if every tap's channels fill
  // whole pairs.
  static bool merges_columns(Index in_c) { return in_c % 2 == 0; }
  static TileFunction tile(int vecs, int rows, DType output) {
    return (output == DType::kBf16 ? bf16_tiles : f32_tiles)[vecs - 1][rows - 1];
  }
};

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  brgemm::pack<Kernel>(p, weight, bias, packed, [](float* row, Index n, Index ci, float w) {
    const Bf16 h = float_to_bf16(w);
    std::memcpy(reinterpret_cast<char*>(row) + (n * 2 + ci % 2) * sizeof(Bf16), &h, sizeof h);
  });
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::avx512_bf16
