#pragma once
// The AVX-512 dot-product tile of the batch-reduce GEMM, shared by bf16 (vdpbf16ps,
// brgemm_bf16_6x64_avx512_bf16.cpp) and int8 (vpdpbusd, brgemm_u8s8_6x64_avx512_vnni.cpp): both
// multiply a group of narrow input channels of one pixel, one 32-bit broadcast, by the packed
// weights of 16 output channels and add the group's products to 32-bit accumulators. They differ
// only in what a Dot traits type supplies:
//
//   using Input, Accumulator            the activation element; __m512 or __m512i
//   kGroup                              input channels per 32-bit broadcast (2 bf16, 4 u8)
//   kChannelParameters                  as brgemm_driver.h's Kernel
//   kNarrowOutput, kSignedOutput        what it writes besides fp32 (bf16 and bf16; u8 and s8)
//   Accumulator zero(), add(a, b)
//   void accumulate(acc, a, b)          acc += the group dot products of broadcast a and weights b
//   __m512 value(acc, v, e)             vector v's fp32 value before the residual: bias (and scale)
//   __m512 add_residual(value, res, mask, whole, v, e)
//   store<Out>(value, dst, mask, whole, v, e)   Out narrower than fp32 (bf16, or u8 and s8)
//
// Only the files compiled with their extension's flags include this header, each with its traits
// in an anonymous namespace, so every instance stays in its own translation unit.
//
// A tile is 6 pixels x 4 vectors (64 channels): 24 accumulators and 4 B vectors of the 32 zmm
// registers, as in the fp32 AVX-512 tile; the A group is a broadcast memory operand. A channel
// count that is not a multiple of kGroup ends with a partial group whose missing channels are zeros
// in the broadcast and in the weights.

#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "brgemm_driver.h"

namespace lasernet::kernels::detail::avx512_dot {

using brgemm::Index;
using brgemm::TileEpilogue;

inline constexpr int kRows = 6;
inline constexpr int kVecs = 4;
inline constexpr Index kLanes = 16;
inline constexpr Index kGroupsPerLine = 16;  // 32-bit groups in a 64-byte cache line
inline constexpr Index kLineBytes = 64;

constexpr Index output_bytes(DType out) { return out == DType::kF32 ? 4 : out == DType::kBf16 ? 2 : 1; }

template <typename Input>
inline __m512i broadcast_group(const Input* a) {
  std::int32_t group;
  std::memcpy(&group, a, sizeof group);
  return _mm512_set1_epi32(group);
}

// The last, partial group: `count` channels, the rest zero.
template <typename Input>
inline __m512i broadcast_partial_group(const Input* a, Index count) {
  std::int32_t group = 0;
  std::memcpy(&group, a, static_cast<std::size_t>(count) * sizeof(Input));
  return _mm512_set1_epi32(group);
}

// One group of one pixel against Vecs vectors of weights.
template <typename Dot, int Vecs>
inline void single_pixel_step(typename Dot::Accumulator (&acc)[Vecs], const typename Dot::Input* a, const float* b) {
  const __m512i av = broadcast_group(a);
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) Dot::accumulate(acc[v], av, _mm512_load_si512(b + v * kLanes));
}

template <typename Dot, int Rows, int Vecs, DType Out>
[[gnu::always_inline]] inline void tile(const typename Dot::Input* a_base, const Index* a_offset, const float* const* b,
                                        int taps, Index k, Index a_step, void* c, Index c_step,
                                        const TileEpilogue<typename Dot::Input>& e) {
  using Input = typename Dot::Input;
  using Accumulator = typename Dot::Accumulator;
  constexpr Index kGroup = Dot::kGroup;
  constexpr Index kOutBytes = output_bytes(Out);
  constexpr Index kResidualRowBytes = Vecs * kLanes * static_cast<Index>(sizeof(Input));
  constexpr Index kOutputRowBytes = Vecs * kLanes * kOutBytes;
  char* const out_bytes = static_cast<char*>(c);
  // The residual and the output are touched only after the whole reduction: fetching their lines
  // now hides a miss to memory behind it.
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    if (e.residual != nullptr) {
      const char* res = reinterpret_cast<const char*>(e.residual + r * e.residual_step);
#pragma GCC unroll 4
      for (Index byte = 0; byte < kResidualRowBytes; byte += kLineBytes) __builtin_prefetch(res + byte, 0, 3);
    }
#pragma GCC unroll 4
    for (Index byte = 0; byte < kOutputRowBytes; byte += kLineBytes)
      __builtin_prefetch(out_bytes + r * c_step * kOutBytes + byte, 1, 3);
  }
  Accumulator acc[Rows][Vecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[r][v] = Dot::zero();
  // The single-pixel tile's extra accumulator sets (see below); unused by the others.
  Accumulator spare[2][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) spare[0][v] = spare[1][v] = Dot::zero();
  const Index groups = k / kGroup, rest = k % kGroup;
  // The next tile's pixels at this tap are fetched one line per row ahead of their use, as in
  // the fp32 tile.
  for (int t = 0; t < taps; ++t) {
    const Input* a = a_base + a_offset[t];
    const float* bp = b[t];
    for (Index i0 = 0; i0 < groups; i0 += kGroupsPerLine) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
      const Index end = i0 + kGroupsPerLine < groups ? i0 + kGroupsPerLine : groups;
      if constexpr (Rows == 1) {
        // One pixel (a padding edge's): Vecs chains alone would wait on the dot product's latency,
        // so consecutive groups go to three sets of accumulators, summed at the end (in a fixed
        // order, so the result is the same for any thread count).
        Index i = i0;
        for (; i + 3 <= end; i += 3) {
          single_pixel_step<Dot, Vecs>(acc[0], a, bp);
          single_pixel_step<Dot, Vecs>(spare[0], a + kGroup, bp + Vecs * kLanes);
          single_pixel_step<Dot, Vecs>(spare[1], a + 2 * kGroup, bp + 2 * Vecs * kLanes);
          a += 3 * kGroup;
          bp += 3 * Vecs * kLanes;
        }
        for (; i < end; ++i) {
          single_pixel_step<Dot, Vecs>(acc[0], a, bp);
          a += kGroup;
          bp += Vecs * kLanes;
        }
        continue;
      }
      // Two bases (pixels 0 and 3) plus 0, 1 or 2 steps, as in the fp32 tile.
      const Input* low = a;
      const Input* high = Rows > 3 ? a + 3 * a_step : a;
      const Index step1 = a_step, step2 = 2 * a_step;
#pragma GCC unroll 2
      for (Index i = i0; i < end; ++i) {
        __m512i bv[Vecs];
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) bv[v] = _mm512_load_si512(bp + v * kLanes);
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) {
          const Input* base = r < 3 ? low : high;
          const int within = r % 3;
          const __m512i av = broadcast_group(within == 0 ? base : within == 1 ? base + step1 : base + step2);
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) Dot::accumulate(acc[r][v], av, bv[v]);
        }
        low += kGroup;
        high += kGroup;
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
        const __m512i av = broadcast_partial_group(a + r * a_step, rest);
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) Dot::accumulate(acc[r][v], av, bv[v]);
      }
    }
  }
  if constexpr (Rows == 1) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[0][v] = Dot::add(acc[0][v], Dot::add(spare[0][v], spare[1][v]));
  }
  const __m512 zero = _mm512_setzero_ps();
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    char* out = out_bytes + r * c_step * kOutBytes;
    const Input* res = e.residual != nullptr ? e.residual + r * e.residual_step : nullptr;
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      // The last vector of a channel count that is not a whole number of vectors stores only its
      // valid lanes: the others belong to the next pixel or a neighbouring concatenation slice.
      const bool whole = v < Vecs - 1 || e.tail == kLanes;
      const __mmask16 mask = whole ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << e.tail) - 1);
      __m512 value = Dot::value(acc[r][v], v, e);
      if (res != nullptr) value = Dot::add_residual(value, res + v * kLanes, mask, whole, v, e);
      // NaN stays NaN, as in PyTorch.
      if (e.relu) value = _mm512_mask_mov_ps(value, _mm512_cmp_ps_mask(value, zero, _CMP_LT_OQ), zero);
      char* dst = out + v * kLanes * kOutBytes;
      if constexpr (Out == DType::kF32) {
        if (whole) {
          _mm512_storeu_ps(reinterpret_cast<float*>(dst), value);
        } else {
          _mm512_mask_storeu_ps(reinterpret_cast<float*>(dst), mask, value);
        }
      } else {
        Dot::template store<Out>(value, dst, mask, whole, v, e);
      }
    }
  }
}

template <typename Dot, DType Out>
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr brgemm::TileFunction<typename Dot::Input> function() {
    return &brgemm::grouped_tile<typename Dot::Input, Rows, output_bytes(Out), &tile<Dot, Rows, Vecs, Out>>;
  }
};

// brgemm_driver.h's Kernel of a Dot.
template <typename Dot>
struct Kernel {
  using Input = typename Dot::Input;
  static constexpr int kRows = avx512_dot::kRows;
  static constexpr int kVecs = avx512_dot::kVecs;
  static constexpr Index kLanes = avx512_dot::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = Dot::kChannelParameters;
  static constexpr int kTapExtraRows = 0;
  static int rows(int) { return kRows; }
  static Index units(Index channels) { return (channels + Dot::kGroup - 1) / Dot::kGroup; }
  // A merged run of kernel_w * in_c channels groups across taps only if every tap's channels fill
  // whole groups.
  static bool merges_columns(Index in_c) { return in_c % Dot::kGroup == 0; }

  // [vecs - 1][rows - 1] per output type.
  static constexpr auto kF32Tiles = brgemm::tile_table<Tiles<Dot, DType::kF32>, kRows, kVecs>();
  static constexpr auto kNarrowTiles = brgemm::tile_table<Tiles<Dot, Dot::kNarrowOutput>, kRows, kVecs>();
  static constexpr auto kSignedTiles = brgemm::tile_table<Tiles<Dot, Dot::kSignedOutput>, kRows, kVecs>();

  static brgemm::TileFunction<Input> tile(int vecs, int rows, DType output) {
    const auto& table = output == DType::kF32 ? kF32Tiles : output == Dot::kSignedOutput ? kSignedTiles : kNarrowTiles;
    return table[vecs - 1][rows - 1];
  }
};

}  // namespace lasernet::kernels::detail::avx512_dot
