#pragma once
// The batch-reduce GEMM tile of AArch64's matrix-multiply-accumulate instructions, USMMLA (int8,
// FEAT_I8MM; brgemm_u8s8_4x24_neon_i8mm.cpp) and BFMMLA (bf16, FEAT_BF16; brgemm_bf16_4x24_neon_bf16.cpp).
// Both multiply a 2 x 8-byte block of one register by the transpose of another's and add the
// 2 x 2 product to four 32-bit accumulators: for USMMLA 2 x 8 u8 by 8 x 2 s8 (32 multiply-adds,
// twice SDOT's 16), for BFMMLA 2 x 4 bf16 by 4 x 2 (16, twice BFDOT's 8), at the dot products'
// issue rate on Neoverse N2 (LLVM 16's model of it).
//
// Here the two rows of the left operand are two pixels of the tile (8 bytes of each one's
// channels) and the right operand's are two output channels (8 bytes of each one's weights), so
// the accumulator holds [pixel 0 x channel 0, 0 x 1, 1 x 0, 1 x 1]. The weights are packed in that
// order once: per tap, per group of 8 bytes of input channels, [output channel][8 bytes]. The
// pixels cannot be, since a tap's pixels start at every offset: each pair is gathered as it is
// read, 16 bytes (two groups) of each of its pixels and a ZIP1 or ZIP2 of their 64-bit halves,
// one FP/ASIMD operation per pair and group beside the 2 * Vecs MMLAs that read it, which is why
// the tile is 12 channel pairs wide (24 channels): 12 of every 13 operations on the pipes multiply.
// (Gathering with LDR and LD1 to the upper lane costs as many operations, and llvm-mca finds the
// MMLAs waiting on its longer latency: docs/performance.md, "Figures behind choices in the code".)
//
// Everything here has internal linkage: each includer is compiled with its own target flags
// (+bf16, +i8mm), and a function the linker merged across them could carry one's instructions to a
// CPU that has only the other's features.
//
// An includer supplies Ops:
//   using Input, Accumulator         the activation element; int32x4_t or float32x4_t
//   kGroup                           channels in 8 bytes (8 u8, 4 bf16)
//   zero(), mmla(acc, pixels, weights), pixel(acc01, acc23, half)
//   Output, kOutputs, output_bytes(out), output_of(dtype)
//   kChannelParameters               as brgemm_driver.h's Kernel
//   store<Vecs, Out>(acc[Vecs], out, residual, epilogue)   one pixel's Vecs x 4 channels
//   store_weight(at, w)              one weight, converted, at its packed place

#include <arm_neon.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <utility>

#include "brgemm_driver.h"

namespace lasernet::kernels::detail::mmla {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;

constexpr int kRows = 4;  // two pixel pairs
constexpr int kVecs = 6;  // of 4 output channels: 12 channel pairs
constexpr Index kLanes = 4;
constexpr Index kGroupBytes = 8;
constexpr Index kGroupsPerLine = 64 / kGroupBytes;

// Both halves of a pixel pair's group: the first pixel's 8 bytes in the lower half, the second's
// in the upper.
inline uint8x16_t load_pair(const std::uint8_t* first, const std::uint8_t* second) {
  return vcombine_u8(vld1_u8(first), vld1_u8(second));
}

// The lower or the upper (High) 8 bytes of 16 of each pixel of a pair, the first pixel's in the
// lower half.
template <bool High>
inline uint8x16_t load_pair_half(const std::uint8_t* first, const std::uint8_t* second) {
  const uint64x2_t x = vreinterpretq_u64_u8(vld1q_u8(first)), y = vreinterpretq_u64_u8(vld1q_u8(second));
  return vreinterpretq_u8_u64(High ? vzip2q_u64(x, y) : vzip1q_u64(x, y));
}

// The same for a partial group (`bytes` of 8), the rest zero, as the packed weights' rest is.
inline uint8x16_t load_partial_pair(const std::uint8_t* first, const std::uint8_t* second, Index bytes) {
  alignas(16) std::uint8_t pair[16] = {};
  std::memcpy(pair, first, static_cast<std::size_t>(bytes));
  std::memcpy(pair + 8, second, static_cast<std::size_t>(bytes));
  return vld1q_u8(pair);
}

// One group of 8 bytes of input channels: each pair's gathered pixels against each channel
// pair's weights, the weights loaded one register at a time just before the pairs that read it.
// The empty asm with a memory clobber keeps each channel pair's weight load below the previous
// pair's MMLAs: GCC 12's pre-allocation scheduler, which does not weigh register pressure here,
// hoisted all twelve weight loads of a group and spilled five accumulators to the stack on every
// group (as in the dot-product tiles).
template <typename Ops, int Pairs, int Cols>
inline void group_step(typename Ops::Accumulator (&acc)[Pairs][Cols], const uint8x16_t (&pixels)[Pairs],
                       const std::uint8_t* b) {
#pragma GCC unroll 16
  for (int j = 0; j < Cols; ++j) {
    asm volatile("" ::: "memory");
    const uint8x16_t weights = vld1q_u8(b + 16 * j);
#pragma GCC unroll 4
    for (int q = 0; q < Pairs; ++q) acc[q][j] = Ops::mmla(acc[q][j], pixels[q], weights);
  }
}

// Two groups. Each half of a pair's 16 bytes is gathered just before its group, the second from a
// second load of the same line: holding both halves through the first group took the two
// registers that GCC 12 then made up with two moves of an accumulator on every step, while the
// second load runs on load pipes that have slots to spare (bench/aarch64_pipeline_model.py).
template <typename Ops, int Pairs, int Cols>
inline void double_step(typename Ops::Accumulator (&acc)[Pairs][Cols], const std::uint8_t* a,
                        const Index (&first)[Pairs], const Index (&second)[Pairs], const std::uint8_t* b) {
  uint8x16_t low[Pairs], high[Pairs];
#pragma GCC unroll 4
  for (int q = 0; q < Pairs; ++q) low[q] = load_pair_half<false>(a + first[q], a + second[q]);
  group_step<Ops>(acc, low, b);
  asm volatile("" ::: "memory");
#pragma GCC unroll 4
  for (int q = 0; q < Pairs; ++q) high[q] = load_pair_half<true>(a + first[q], a + second[q]);
  group_step<Ops>(acc, high, b + kGroupBytes * Cols * 2);
}

// Not inlined into brgemm::grouped_tile: there GCC ran out of registers and the USMMLA loop took
// 80 loads an iteration instead of the planned ones (bench/aarch64_pipeline_model.py).
template <typename Ops, int Rows, int Vecs, typename Ops::Output Out>
[[gnu::hot, gnu::noinline]] void tile(const typename Ops::Input* a_base, const Index* a_offset, const float* const* b,
                                      int taps, Index k, Index a_step, void* c, Index c_step,
                                      const TileEpilogue<typename Ops::Input>& e) {
  using Input = typename Ops::Input;
  using Accumulator = typename Ops::Accumulator;
  constexpr int kPairs = (Rows + 1) / 2;
  constexpr int kCols = 2 * Vecs;
  constexpr Index kOutBytes = Ops::output_bytes(Out);
  constexpr Index kInputBytes = sizeof(Input);
  char* const out_bytes = static_cast<char*>(c);
  brgemm::prefetch_output_lines<Rows>(e, out_bytes, c_step * kOutBytes);
  Accumulator acc[kPairs][kCols];
#pragma GCC unroll 4
  for (int q = 0; q < kPairs; ++q)
#pragma GCC unroll 16
    for (int j = 0; j < kCols; ++j) acc[q][j] = Ops::zero();
  // Byte offsets of each pair's pixels from the tap's first. An odd tile's last pair reads its
  // one pixel twice and stores one.
  Index first[kPairs], second[kPairs];
#pragma GCC unroll 4
  for (int q = 0; q < kPairs; ++q) {
    first[q] = 2 * q * a_step * kInputBytes;
    second[q] = (2 * q + 1 < Rows ? 2 * q + 1 : 2 * q) * a_step * kInputBytes;
  }
  const Index groups = k / Ops::kGroup, rest_bytes = k % Ops::kGroup * kInputBytes;
  for (int t = 0; t < taps; ++t) {
    const auto* a = reinterpret_cast<const std::uint8_t*>(a_base + a_offset[t]);
    const auto* bp = reinterpret_cast<const std::uint8_t*>(b[t]);
    Index g = 0;
    for (; g + 2 <= groups; g += 2) {
      // The next tile's pixels at this tap, one line per row ahead of their use, as in the fp32
      // tile.
      if (g % kGroupsPerLine == 0) {
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step * kInputBytes, 0, 3);
      }
      double_step<Ops>(acc, a, first, second, bp);
      a += 2 * kGroupBytes;
      bp += 2 * kGroupBytes * kCols * 2;
    }
    if (g < groups) {
      uint8x16_t pixels[kPairs];
#pragma GCC unroll 4
      for (int q = 0; q < kPairs; ++q) pixels[q] = load_pair(a + first[q], a + second[q]);
      group_step<Ops>(acc, pixels, bp);
      a += kGroupBytes;
      bp += kGroupBytes * kCols * 2;
    }
    if (rest_bytes != 0) {
      uint8x16_t pixels[kPairs];
#pragma GCC unroll 4
      for (int q = 0; q < kPairs; ++q) pixels[q] = load_partial_pair(a + first[q], a + second[q], rest_bytes);
      group_step<Ops>(acc, pixels, bp);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    Accumulator pixel[Vecs];
#pragma GCC unroll 8
    for (int v = 0; v < Vecs; ++v) pixel[v] = Ops::pixel(acc[r / 2][2 * v], acc[r / 2][2 * v + 1], r % 2);
    Ops::template store<Vecs, Out>(pixel, out_bytes + r * c_step * kOutBytes,
                                   e.residual != nullptr ? e.residual + r * e.residual_step : nullptr, e);
  }
}

template <typename Ops, typename Ops::Output Out>
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr brgemm::TileFunction<typename Ops::Input> function() {
    return &brgemm::grouped_tile<typename Ops::Input, Rows, Ops::output_bytes(Out), &tile<Ops, Rows, Vecs, Out>>;
  }
};

template <typename Ops, int... Outs>
constexpr auto tile_tables(std::integer_sequence<int, Outs...>) {
  return std::array<std::array<std::array<brgemm::TileFunction<typename Ops::Input>, kRows>, kVecs>, sizeof...(Outs)>{
      brgemm::tile_table<Tiles<Ops, static_cast<typename Ops::Output>(Outs)>, kRows, kVecs>()...};
}

template <typename Ops>
struct Kernel {
  using Input = typename Ops::Input;
  static constexpr int kRows = mmla::kRows;
  static constexpr int kVecs = mmla::kVecs;
  static constexpr Index kLanes = mmla::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = Ops::kChannelParameters;
  static constexpr int kTapExtraRows = 0;
  // Two 4-byte units per group: a group of every output channel takes two rows' room.
  static int rows(int) { return kRows; }
  static Index units(Index channels) { return 2 * ((channels + Ops::kGroup - 1) / Ops::kGroup); }
  // A merged run of kernel_w * in_c channels groups across taps only if every tap's channels fill
  // whole groups.
  static bool merges_columns(Index in_c) { return in_c % Ops::kGroup == 0; }
  // [output][vecs - 1][rows - 1]
  static constexpr auto tables = tile_tables<Ops>(std::make_integer_sequence<int, Ops::kOutputs>{});
  static brgemm::TileFunction<Input> tile(int vecs, int rows, DType output) {
    return tables[static_cast<int>(Ops::output_of(output))][vecs - 1][rows - 1];
  }
};

// The weights in the order above, each converted by Ops::store_weight, and the bias.
template <typename Ops>
void pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  using K = Kernel<Ops>;
  const brgemm::PackedLayout<K> layout{p};
  const Index rows = layout.tap_rows();
  std::fill(packed, packed + layout.packed_units(), 0.0f);
  brgemm::for_each_weight<K>(
      p, weight, packed, [&](float* block_base, Index width, Index tap, Index ci, Index n, float w) {
        char* group = reinterpret_cast<char*>(block_base + (tap * rows + 2 * (ci / Ops::kGroup)) * width);
        Ops::store_weight(group + n * kGroupBytes + ci % Ops::kGroup * static_cast<Index>(sizeof(typename Ops::Input)),
                          w);
      });
  if (bias != nullptr) std::copy(bias, bias + p.out_c, packed + layout.bias_offset());
}

}  // namespace
}  // namespace lasernet::kernels::detail::mmla
