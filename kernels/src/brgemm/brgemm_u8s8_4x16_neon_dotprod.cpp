// The batch-reduce GEMM convolution over u8 NHWC activations with AArch64's FEAT_DotProd: SDOT
// multiplies four s8 input channels by four s8 weights and adds the four products to an s32
// accumulator, the work of vpdpbusd (brgemm_u8s8_6x64_avx512_vnni.cpp) four lanes wide. The walk over rows,
// phases and taps is brgemm_driver.h's; this file has the tile. CMake compiles it with +dotprod;
// the implementation list runs it only where the CPU reports dotprod.
//
// DotProd has no u8 x s8 form (SUDOT needs FEAT_I8MM, which Cortex-A78 lacks), so the tile flips
// each activation's top bit, a - 128 as s8, and adds back 128 * (the sum of the tap's weights),
// which the packing stores as one more row after each tap's weights. The tile cannot skip that
// per tap: edge pixels reduce only the taps inside the input.
//
// Where the CPU has FEAT_I8MM, brgemm_u8s8_4x24_neon_i8mm.cpp's USMMLA tile runs instead: it takes the
// u8 activations as they are, and does twice the multiply-accumulates per instruction.
//
// Channels 4i .. 4i + 3 of one pixel are one 32-bit lane, as the packed B holds weight quadruples:
// row i of a tap is [out channel][4] s8. Sixteen channels of a pixel are one load, flipped once,
// whose four lanes feed SDOT's by-element form. A channel count that is not a multiple of 4 ends
// with a partial quadruple whose missing bytes are zeros in the activations and in the weights.
//
// The reduction is exact (integers), so the only roundings are the epilogue's
// (neon_int8_epilogue.h).

#include <arm_neon.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "conv/conv_variant.h"
#include "neon_int8_epilogue.h"

namespace lasernet::kernels::detail::neon_dotprod {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;
using neon_int8::kLanes;
using neon_int8::Output;

// 4 pixels x 4 vectors (16 channels): 16 accumulators, 4 pixels' 16 channels, 4 B vectors and the
// flipping constant of the 32 NEON registers. Five pixels fit on paper (30 registers) but GCC
// spilled accumulators there (bench/aarch64_pipeline_model.py compares the two).
constexpr int kRows = 4;
constexpr int kVecs = 4;
constexpr Index kQuadsPerLoad = 4;   // one 16-byte load of a pixel's channels
constexpr Index kQuadsPerLine = 16;  // channel quadruples in a 64-byte cache line
constexpr std::int32_t kFlip = 128;  // a - kFlip is the s8 SDOT reads

using Activations = int8x16_t;

// Sixteen activations as SDOT reads them: less 128, as s8.
inline Activations prepare(uint8x16_t a) { return vreinterpretq_s8_u8(veorq_u8(a, vdupq_n_u8(0x80))); }

// acc += the four-byte dot products of the weights `w` and the activations `a`, lane by lane.
inline int32x4_t dot(int32x4_t acc, int8x16_t w, Activations a) { return vdotq_s32(acc, w, a); }

// The same against quadruple `Lane` of `a` in every lane.
template <int Lane>
inline int32x4_t dot_lane(int32x4_t acc, int8x16_t w, Activations a) {
  return vdotq_laneq_s32(acc, w, a, Lane);
}

inline int8x16_t load_weights(const float* b) { return vreinterpretq_s8_f32(vld1q_f32(b)); }

// One quadruple (or the last, partial one: `count` channels, the rest zero), prepared, in every lane.
inline Activations broadcast_quad(const std::uint8_t* a, Index count = 4) {
  std::uint32_t quad = 0;
  std::memcpy(&quad, a, static_cast<std::size_t>(count));
  return prepare(vreinterpretq_u8_u32(vdupq_n_u32(quad)));
}

template <int Vecs>
inline void quad_step(int32x4_t (&acc)[Vecs], Activations av, const float* b) {
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) acc[v] = dot(acc[v], load_weights(b + v * kLanes), av);
}

// The empty asm with a memory clobber keeps this lane's weight loads from being hoisted above the
// previous lane's dot products: GCC 12's pre-allocation scheduler, which does not weigh register
// pressure here, loaded all 16 weight vectors of a four-lane step at once and spilled accumulators
// to the stack on every step (bench/aarch64_pipeline_model.py shows the spills).
template <int Lane, int Rows, int Vecs>
inline void lane_step(int32x4_t (&acc)[Rows][Vecs], const Activations (&av)[Rows], const float* b) {
  asm volatile("" ::: "memory");
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) {
    const int8x16_t bv = load_weights(b + v * kLanes);
#pragma GCC unroll 16
    for (int r = 0; r < Rows; ++r) acc[r][v] = dot_lane<Lane>(acc[r][v], bv, av[r]);
  }
}

template <int Rows, int Vecs, Output Out>
[[gnu::always_inline]] inline void tile(const std::uint8_t* a_base, const Index* a_offset, const float* const* b,
                                        int taps, Index k, Index a_step, void* c, Index c_step,
                                        const TileEpilogue<std::uint8_t>& e) {
  constexpr Index kOutBytes = neon_int8::output_bytes(Out);
  char* const out_bytes = static_cast<char*>(c);
  brgemm::prefetch_output_lines<Rows>(e, out_bytes, c_step * kOutBytes);
  int32x4_t acc[Rows][Vecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[r][v] = vdupq_n_s32(0);
  // The single-pixel tile's extra accumulator sets (see below); unused by the others.
  int32x4_t spare[2][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) spare[0][v] = spare[1][v] = vdupq_n_s32(0);
  const Index quads = k / 4, rest = k % 4;
  const Index row_units = Vecs * kLanes;
  for (int t = 0; t < taps; ++t) {
    const std::uint8_t* a = a_base + a_offset[t];
    const float* bp = b[t];
    Index i = 0;
    if constexpr (Rows == 1) {
      // One pixel (a padding edge's): Vecs chains alone would wait on SDOT's latency, so
      // consecutive quadruples go to three sets of accumulators, summed at the end (exactly:
      // integers).
      for (; i + 3 <= quads; i += 3) {
        quad_step<Vecs>(acc[0], broadcast_quad(a), bp);
        quad_step<Vecs>(spare[0], broadcast_quad(a + 4), bp + row_units);
        quad_step<Vecs>(spare[1], broadcast_quad(a + 8), bp + 2 * row_units);
        a += 12;
        bp += 3 * row_units;
      }
    } else {
      for (; i + kQuadsPerLoad <= quads; i += kQuadsPerLoad) {
        // The next tile's pixels at this tap, one line per row ahead of their use, as in the
        // fp32 tile.
        if (i % kQuadsPerLine == 0) {
#pragma GCC unroll 16
          for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
        }
        Activations av[Rows];
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) av[r] = prepare(vld1q_u8(a + r * a_step));
        lane_step<0>(acc, av, bp);
        lane_step<1>(acc, av, bp + row_units);
        lane_step<2>(acc, av, bp + 2 * row_units);
        lane_step<3>(acc, av, bp + 3 * row_units);
        a += 4 * kQuadsPerLoad;
        bp += kQuadsPerLoad * row_units;
      }
    }
    for (; i < quads; ++i) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) quad_step<Vecs>(acc[r], broadcast_quad(a + r * a_step), bp);
      a += 4;
      bp += row_units;
    }
    if (rest != 0) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) quad_step<Vecs>(acc[r], broadcast_quad(a + r * a_step, rest), bp);
    }
  }
  if constexpr (Rows == 1) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[0][v] = vaddq_s32(acc[0][v], vaddq_s32(spare[0][v], spare[1][v]));
  }
  // 128 * the weights' sums of the taps reduced, the same for every pixel of the tile: summed after
  // the reduction, so that they hold no register during it.
  int32x4_t flipped[Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) flipped[v] = vdupq_n_s32(0);
  const Index sums_row = (quads + (rest != 0 ? 1 : 0)) * row_units;
  for (int t = 0; t < taps; ++t) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v)
      flipped[v] = vaddq_s32(flipped[v], vreinterpretq_s32_f32(vld1q_f32(b[t] + sums_row + v * kLanes)));
  }
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    int32x4_t exact[Vecs];
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) exact[v] = vaddq_s32(acc[r][v], flipped[v]);
    neon_int8::store_pixel<Vecs, Out>(exact, out_bytes + r * c_step * kOutBytes,
                                      e.residual != nullptr ? e.residual + r * e.residual_step : nullptr, e);
  }
}

using TileFunction = brgemm::TileFunction<std::uint8_t>;

template <Output Out>
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr TileFunction function() {
    return &brgemm::grouped_tile<std::uint8_t, Rows, neon_int8::output_bytes(Out), &tile<Rows, Vecs, Out>>;
  }
};

// [vecs - 1][rows - 1], writing u8, s8 and fp32.
constexpr auto u8_tiles = brgemm::tile_table<Tiles<Output::kU8>, kRows, kVecs>();
constexpr auto s8_tiles = brgemm::tile_table<Tiles<Output::kS8>, kRows, kVecs>();
constexpr auto f32_tiles = brgemm::tile_table<Tiles<Output::kF32>, kRows, kVecs>();

struct Kernel {
  using Input = std::uint8_t;
  static constexpr int kRows = neon_dotprod::kRows;
  static constexpr int kVecs = neon_dotprod::kVecs;
  static constexpr Index kLanes = neon_int8::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = 4;
  // The row of 128 * the weights' sums after each tap's weights.
  static constexpr int kTapExtraRows = 1;
  static int rows(int) { return kRows; }
  static Index units(Index channels) { return (channels + 3) / 4; }
  // Each tap's sums row lies between its weights and the next tap's, so taps never merge.
  static bool merges_columns(Index) { return false; }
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
  // Each tap's sums row: 128 * the sum over input channels of the tap's weights, per output
  // channel, as s32 (|sum| <= 128 * 127 * in_c fits for any in_c the engine takes).
  const brgemm::PackedLayout<Kernel> layout{p};
  const Index sums_row = layout.tap_units(), rows = layout.tap_rows();
  brgemm::for_each_weight<Kernel>(p, weight, packed,
                                  [&](float* block_base, Index width, Index tap, Index, Index n, float w) {
                                    float* sum = block_base + (tap * rows + sums_row) * width + n;
                                    std::int32_t value;
                                    std::memcpy(&value, sum, sizeof value);
                                    value += kFlip * static_cast<std::int32_t>(w);
                                    std::memcpy(sum, &value, sizeof value);
                                  });
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::neon_dotprod

LASERNET_BRGEMM_VARIANT(brgemm_u8s8_4x16_neon_dotprod, DType::kU8, kNeonFeatures | kFeatureDotProd, neon_dotprod)
