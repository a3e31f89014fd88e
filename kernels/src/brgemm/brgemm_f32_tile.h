#pragma once
// The fp32 tile of the batch-reduce GEMM for one ISA: Rows pixels x Vecs vectors of output
// channels held in registers through a reduction over taps and input channels, then its epilogue
// (residual, ReLU) and one store. brgemm_f32_xsimd.cpp's convolution and winograd_f32_xsimd.cpp's
// GEMM over the transformed points both run it. Only files compiled with an ISA's flags include
// this header (LASERNET_GEMM_ISA names the namespace), and its instances stay in each file's
// anonymous namespace, so no ISA-flagged copy of an inline function is linked into another file.

#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "brgemm_driver.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA {
namespace {

using brgemm::Index;
using brgemm::TileEpilogue;

#if defined(LASERNET_GEMM_AVX512)
using Arch = xsimd::avx512f;
// 6 pixels x 4 vectors (64 channels): 24 accumulators and 4 B vectors of the 32 zmm registers; the
// A element is a broadcast memory operand of the FMA. 64 divides LaserNet's widths.
constexpr int kRows = 6;
constexpr int kVecs = 4;
constexpr int rows_for(int) { return kRows; }
constexpr int kRegisters = 32;
// A one-tap reduction this deep or shallower keeps its weights in registers (resident_weights_run):
// 6 x 4 of them, 4 accumulators and a broadcast.
constexpr Index kResidentDepth = 6;
#elif defined(LASERNET_GEMM_AVX2)
using Arch = xsimd::fma3<xsimd::avx2>;
// 3 pixels x 4 vectors (32 channels), as oneDNN's jit:avx2 convolution holds its tile: 12
// accumulators, the 3 pixels' broadcasts and one B vector at a time fill the 16 ymm registers,
// and a k step loads 7 times for 12 FMAs, where 6 pixels x 2 vectors loads 8 times (6 of them
// broadcasts) and fell further below the FMA peak on LaserNet's 3x3 layers (docs/performance.md,
// "Figures behind choices in the code"). The 2- and 3-vector blocks of a channel count that is
// not a multiple of 32 take 6 and 4 pixels, so that they too hold 12 accumulators.
constexpr int kRows = 6;
constexpr int kVecs = 4;
constexpr int rows_for(int vecs) { return vecs == 4 ? 3 : vecs == 3 ? 4 : 6; }
constexpr int kRegisters = 16;
// 16 registers hold no 5-channel tap's 20 weight vectors.
constexpr Index kResidentDepth = 0;
#elif defined(LASERNET_GEMM_NEON)
using Arch = xsimd::neon64;
// 5 pixels x 4 vectors (16 channels): 20 accumulators, 4 B vectors and 5 A values of the 32 NEON
// registers. FMLA has no memory operand, so each pixel's A takes a register (the by-element form
// reads it); six pixels need 34 and GCC spilled three accumulators to the stack on every k step.
// 20 independent FMA chains cover four pipes of latency 4 (Neoverse V1) and two (N2, Cortex-A78).
constexpr int kRows = 5;
constexpr int kVecs = 4;
constexpr int rows_for(int) { return kRows; }
constexpr int kRegisters = 32;
// The registers would hold them as on AVX-512, but no AArch64 machine here could measure it.
constexpr Index kResidentDepth = 0;
#else
#error "define LASERNET_GEMM_AVX512, LASERNET_GEMM_AVX2 or LASERNET_GEMM_NEON"
#endif

using Batch = xsimd::batch<float, Arch>;
constexpr Index kLanes = static_cast<Index>(Batch::size);
constexpr Index kLanesPerLine = 16;  // floats in a 64-byte cache line

// AVX2's FMA has no broadcast memory operand, and it has 16 registers: there a k step broadcasts
// its Rows pixels into registers first and streams the B vectors past them one at a time, wherever
// Rows * Vecs accumulators, Rows broadcasts and one B vector fit. Otherwise (and on AVX-512, whose
// FMA broadcasts from memory, and NEON, whose FMLA reads a lane) it holds the Vecs B vectors and
// takes one pixel at a time.
template <int Rows, int Vecs>
constexpr bool broadcast_first() {
  return kRegisters == 16 && Rows * Vecs + Rows + 1 <= kRegisters;
}

// One channel of one pixel against Vecs vectors of weights.
template <int Vecs>
inline void single_pixel_step(Batch (&acc)[Vecs], float a, const float* b) {
  const Batch av(a);
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) acc[v] = xsimd::fma(av, Batch::load_aligned(b + v * kLanes), acc[v]);
}

// One output pixel's epilogue: the residual (where add_residual), the ReLU, the one store.
template <int Vecs>
[[gnu::always_inline]] inline void store_pixel(const Batch (&acc)[Vecs], float* out, bool add_residual,
                                               const float* res, const TileEpilogue<float>& e) {
  const Batch zero(0.0f);
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) {
    Batch value = acc[v];
    if (v < Vecs - 1 || e.tail == kLanes) {
      if (add_residual) value += Batch::load_unaligned(res + v * kLanes);
      if (e.relu) value = xsimd::select(value < zero, zero, value);  // NaN stays NaN, as in PyTorch
      value.store_unaligned(out + v * kLanes);
    } else {
      // The last vector of a channel count that is not a whole number of vectors: the lanes past
      // it belong to the next pixel (or the neighbouring slice of a concatenation).
      alignas(64) float lanes[kLanes];
      value.store_aligned(lanes);
      for (Index l = 0; l < e.tail; ++l) {
        float x = lanes[l] + (add_residual ? res[v * kLanes + l] : 0.0f);
        if (e.relu && x < 0.0f) x = 0.0f;
        out[v * kLanes + l] = x;
      }
    }
  }
}

// Whether a tile adds a residual: known where its run of tiles is dispatched, or tested in the
// tile (kTested, as on NEON: see grouped).
enum class Residual { kAbsent, kPresent, kTested };

// A brgemm::TileFunction: B of a tap is [k][Vecs * kLanes].
template <int Rows, int Vecs, Residual R>
[[gnu::always_inline]] inline void tile(const float* a_base, const Index* a_offset, const float* const* b, int taps,
                                        Index k, Index a_step, void* c_void, Index c_step,
                                        const TileEpilogue<float>& e) {
  float* c = static_cast<float*>(c_void);
  const float* residual = R == Residual::kAbsent ? nullptr : e.residual;
  const bool add_residual = R == Residual::kPresent || (R == Residual::kTested && residual != nullptr);
  // The residual and the output are touched only after the whole reduction: fetching their lines
  // now hides a miss to memory behind it. A reduction of a few dozen steps ends before the
  // output's lines could arrive, and there the prefetches only take load slots from the
  // reduction's own loads (docs/performance.md, "Figures behind choices in the code").
  const bool prefetch_output = k * taps > 64;
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      if (add_residual) __builtin_prefetch(residual + r * e.residual_step + v * kLanes, 0, 3);
      if (prefetch_output) __builtin_prefetch(c + r * c_step + v * kLanes, 1, 3);
    }
  }
  // The accumulators start at the bias, which spares the epilogue an add per vector: a fifth of
  // the FMA unit's work where the reduction is a few channels deep.
  Batch acc[Rows][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) {
    const Batch bias = Batch::load_aligned(e.bias + v * kLanes);
#pragma GCC unroll 16
    for (int r = 0; r < Rows; ++r) acc[r][v] = bias;
  }
  // The single-pixel tile's extra accumulator sets (see below); unused by the others.
  Batch spare[2][Vecs];
#pragma GCC unroll 4
  for (int v = 0; v < Vecs; ++v) spare[0][v] = spare[1][v] = Batch(0.0f);
  // The next tile's A, the Rows pixels after this tile's at the same tap, is fetched one line per
  // row and 16 channels ahead of its use. The hardware prefetcher does not follow pixels strided
  // apart (a stride-2 convolution, a slice of a concatenation, a 1x1 layer reading from memory);
  // on contiguous rows the extra load slot is free (docs/performance.md, "Figures behind choices
  // in the code").
  for (int t = 0; t < taps; ++t) {
    const float* a = a_base + a_offset[t];
    const float* bp = b[t];
    for (Index i0 = 0; i0 < k; i0 += kLanesPerLine) {
#pragma GCC unroll 16
      for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
      const Index end = i0 + kLanesPerLine < k ? i0 + kLanesPerLine : k;
      if constexpr (Rows == 1) {
        // One pixel (a padding edge's): Vecs FMA chains alone would wait on the FMA latency, so
        // consecutive channels go to three sets of accumulators, summed at the end (a fixed
        // order, so the result is the same for any thread count).
        Index i = i0;
        for (; i + 3 <= end; i += 3) {
          single_pixel_step<Vecs>(acc[0], a[0], bp);
          single_pixel_step<Vecs>(spare[0], a[1], bp + Vecs * kLanes);
          single_pixel_step<Vecs>(spare[1], a[2], bp + 2 * Vecs * kLanes);
          a += 3;
          bp += 3 * Vecs * kLanes;
        }
        for (; i < end; ++i) {
          single_pixel_step<Vecs>(acc[0], *a, bp);
          ++a;
          bp += Vecs * kLanes;
        }
        continue;
      }
      // The pixels' addresses as two bases (pixels 0 and 3) plus 0, 1 or 2 steps: four general
      // registers instead of one per pixel, which left GCC reloading an offset from the stack
      // on every k step of the AVX2 tile.
      const float* low = a;
      const float* high = Rows > 3 ? a + 3 * a_step : a;
      const Index step1 = a_step, step2 = 2 * a_step;
      const auto pixel_channel = [&](int r) {
        const float* base = r < 3 ? low : high;
        const int within = r % 3;
        return within == 0 ? *base : within == 1 ? base[step1] : base[step2];
      };
      if constexpr (broadcast_first<Rows, Vecs>()) {
#pragma GCC unroll 2
        for (Index i = i0; i < end; ++i) {
          Batch av[Rows];
#pragma GCC unroll 16
          for (int r = 0; r < Rows; ++r) av[r] = Batch(pixel_channel(r));
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) {
            const Batch bv = Batch::load_aligned(bp + v * kLanes);
#pragma GCC unroll 16
            for (int r = 0; r < Rows; ++r) acc[r][v] = xsimd::fma(av[r], bv, acc[r][v]);
          }
          ++low;
          ++high;
          bp += Vecs * kLanes;
        }
      } else {
#pragma GCC unroll 2
        for (Index i = i0; i < end; ++i) {
          Batch bv[Vecs];
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) bv[v] = Batch::load_aligned(bp + v * kLanes);
#pragma GCC unroll 16
          for (int r = 0; r < Rows; ++r) {
            const Batch av(pixel_channel(r));
#pragma GCC unroll 4
            for (int v = 0; v < Vecs; ++v) acc[r][v] = xsimd::fma(av, bv[v], acc[r][v]);
          }
          ++low;
          ++high;
          bp += Vecs * kLanes;
        }
      }
      a = low;
    }
  }
  if constexpr (Rows == 1) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[0][v] = acc[0][v] + (spare[0][v] + spare[1][v]);
  }
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
    store_pixel<Vecs>(acc[r], c + r * c_step, add_residual, add_residual ? residual + r * e.residual_step : nullptr, e);
}

using TileFunction = brgemm::TileFunction<float>;

// Where the whole reduction is one tap of at most kResidentDepth channels (the 5-channel first
// layer's 1x1 projection), the tap's weights fit in registers beside one pixel's accumulators and
// stay there for the whole run of pixels: a pixel is then its bias, Depth x Vecs FMAs against
// registers and its store. The tiles reload the weights at every k step of every tile, which on a
// reduction this shallow costs more load slots than the FMAs it feeds (docs/performance.md,
// "Figures behind choices in the code"). The sums run in the tiles' order (from the bias,
// channel by channel), so a pixel's result does not depend on which path took it.
template <int Depth, int Vecs, bool HasResidual>
[[gnu::noinline]] void resident_weights_run(const float* a, const float* b, Index pixels, Index a_step, float* c,
                                            Index c_step, const TileEpilogue<float>& epilogue) {
  // A copy whose address does not escape: otherwise the stores might alias its fields, and GCC
  // reloaded the ReLU flag for every vector.
  const TileEpilogue<float> e = epilogue;
  Batch weights[Depth][Vecs];
#pragma GCC unroll 8
  for (int i = 0; i < Depth; ++i)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) weights[i][v] = Batch::load_aligned(b + (i * Vecs + v) * kLanes);
  const float* res = HasResidual ? e.residual : nullptr;
  for (Index j = 0; j < pixels; ++j) {
    Batch acc[Vecs];
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[v] = Batch::load_aligned(e.bias + v * kLanes);
#pragma GCC unroll 8
    for (int i = 0; i < Depth; ++i) {
      const Batch av(a[i]);
#pragma GCC unroll 4
      for (int v = 0; v < Vecs; ++v) acc[v] = xsimd::fma(av, weights[i][v], acc[v]);
    }
    store_pixel<Vecs>(acc, c, HasResidual, res, e);
    a += a_step;
    c += c_step;
    if (HasResidual) res += e.residual_step;
  }
}

// resident_weights_run for a depth known only at run time, 1 to kResidentDepth.
template <int Vecs, bool HasResidual, int Depth = 1>
void run_resident(Index depth, const float* a, const float* b, Index pixels, Index a_step, float* c, Index c_step,
                  const TileEpilogue<float>& e) {
  if constexpr (Depth < kResidentDepth) {
    if (depth != Depth) return run_resident<Vecs, HasResidual, Depth + 1>(depth, a, b, pixels, a_step, c, c_step, e);
  }
  resident_weights_run<Depth, Vecs, HasResidual>(a, b, pixels, a_step, c, c_step, e);
}

// The kernel's brgemm::TileFunction. Whether there is a residual is decided once per run of
// tiles, not in every tile: with the test inside, GCC kept the residual's addresses live through
// the tile on x86 and spilled them. On NEON the other way round: GCC 12 spilled two accumulators
// of the 5 x 4 tile without a residual (bench/aarch64_pipeline_model.py models both), so there
// the tile keeps the test (docs/performance.md, "Figures behind choices in the code").
template <int Rows, int Vecs>
void grouped(const float* a_base, const Index* a_offset, const float* const* b, int taps, Index depth, Index a_step,
             void* c, Index c_step, Index groups, const TileEpilogue<float>& e) {
  if constexpr (kResidentDepth > 0) {
    if (taps == 1 && depth <= kResidentDepth) {
      auto* out = static_cast<float*>(c);
      const float* a = a_base + a_offset[0];
      if (e.residual != nullptr)
        run_resident<Vecs, true>(depth, a, b[0], groups * Rows, a_step, out, c_step, e);
      else
        run_resident<Vecs, false>(depth, a, b[0], groups * Rows, a_step, out, c_step, e);
      return;
    }
  }
  if constexpr (std::is_same_v<Arch, xsimd::neon64>) {
    brgemm::grouped_tile<float, Rows, 4, &tile<Rows, Vecs, Residual::kTested>>(a_base, a_offset, b, taps, depth, a_step,
                                                                               c, c_step, groups, e);
  } else if (e.residual != nullptr) {
    brgemm::grouped_tile<float, Rows, 4, &tile<Rows, Vecs, Residual::kPresent>>(a_base, a_offset, b, taps, depth,
                                                                                a_step, c, c_step, groups, e);
  } else {
    brgemm::grouped_tile<float, Rows, 4, &tile<Rows, Vecs, Residual::kAbsent>>(a_base, a_offset, b, taps, depth, a_step,
                                                                               c, c_step, groups, e);
  }
}

// Only the tiles the driver calls (rows_for) are instantiated: the others would spill.
struct Tiles {
  template <int Rows, int Vecs>
  static constexpr TileFunction function() {
    if constexpr (Rows <= rows_for(Vecs))
      return &grouped<Rows, Vecs>;
    else
      return nullptr;
  }
};

// tile_functions[vecs - 1][rows - 1]
constexpr auto tile_functions = brgemm::tile_table<Tiles, kRows, kVecs>();

}  // namespace
}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA
