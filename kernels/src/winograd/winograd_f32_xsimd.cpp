// Winograd F(4x4, 3x3) over fp32 NHWC activations for one ISA (winograd_f4x3.h has the algorithm
// and the layout). CMake compiles this file once per ISA with that ISA's flags, beside
// brgemm_f32_xsimd.cpp, whose register tile (brgemm_f32_tile.h) is the GEMM here too.
//
// Per thread, per block of tiles (consecutive in row-major tile order, the same blocks for any
// thread count, so a tile's arithmetic does not depend on it): the input transform writes V for
// the block, then per block of output channels the tile multiplies V's rows at each of the 36
// points by that point's U into M, and the output transform turns M into the block's 4x4 output
// pixels with the epilogue. V and M stay in the L2 cache; U streams through it once per block of
// tiles.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <xsimd/xsimd.hpp>

#include "brgemm/brgemm_f32_tile.h"
#include "conv/conv_variant.h"
#include "cpu/parallel.h"
#include "winograd/winograd_f4x3.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA {
namespace {

namespace wg = detail::winograd;
using wg::kPoints;

#if defined(LASERNET_GEMM_AVX512)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_avx512
#define LASERNET_WINOGRAD_FEATURES kAvx512Features
#elif defined(LASERNET_GEMM_AVX2)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_avx2
#define LASERNET_WINOGRAD_FEATURES kAvx2Features
#elif defined(LASERNET_GEMM_NEON)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_neon
#define LASERNET_WINOGRAD_FEATURES kNeonFeatures
#endif

// V and M of a thread's block of tiles take half of a 1 MiB L2 (Zen 4 and 5, Sapphire Rapids'
// 2 MiB hold it twice), leaving the rest to the point's U as it streams past; AVX2 and NEON cores
// have 256 KiB to 1 MiB.
#if defined(LASERNET_GEMM_AVX512)
constexpr Index kWorkingSetBytes = 512 * 1024;
#else
constexpr Index kWorkingSetBytes = 192 * 1024;
#endif

// The cost model (winograd_f4x3.h, applies): Winograd where both sides have this many channels,
// the fewest from which it measured faster than the direct kernel at every wider count, at 1 and 2
// threads (bench/winograd_crossover.cpp; docs/performance.md, "Winograd"). On AVX-512 a
// 24-channel layer pads its vectors of 16 to 32, which costs Winograd more than the direct kernel.
// No AArch64 machine here could measure NEON's, so it takes Winograd only from 64 channels, where
// both x86 levels gain the most.
#if defined(LASERNET_GEMM_AVX512)
constexpr Index kMinChannels = 32;
#elif defined(LASERNET_GEMM_AVX2)
constexpr Index kMinChannels = 16;
#else
constexpr Index kMinChannels = 64;
#endif

constexpr Index kBlock = kLanes * kVecs;
constexpr wg::Blocking kBlocking{kLanes, kBlock, rows_for(kVecs), kWorkingSetBytes / 4};

// `count` (< kLanes) floats from `p` into a vector, the rest zero.
inline Batch load_partial(const float* p, Index count) {
  alignas(64) float lanes[kLanes] = {};
  std::memcpy(lanes, p, static_cast<std::size_t>(count) * sizeof(float));
  return Batch::load_aligned(lanes);
}

// B^T x of six vectors: the rows of F(4, 3)'s B^T (winograd_f4x3.h) as sums.
[[gnu::always_inline]] inline void input_rows(const Batch (&x)[6], Batch (&r)[6]) {
  const Batch four(4.0f), five(5.0f), two(2.0f);
  r[0] = xsimd::fma(four, x[0], xsimd::fnma(five, x[2], x[4]));
  r[1] = xsimd::fnma(four, x[1] + x[2], x[3] + x[4]);
  r[2] = xsimd::fma(four, x[1] - x[2], x[4] - x[3]);
  r[3] = xsimd::fma(two, x[3] - x[1], x[4] - x[2]);
  r[4] = xsimd::fma(two, x[1] - x[3], x[4] - x[2]);
  r[5] = xsimd::fma(four, x[1], xsimd::fnma(five, x[3], x[5]));
}

// A^T m of six vectors: the rows of F(4, 3)'s A^T as sums.
[[gnu::always_inline]] inline void output_rows(const Batch (&m)[6], Batch (&o)[4]) {
  const Batch two(2.0f), four(4.0f), eight(8.0f);
  const Batch sum12 = m[1] + m[2], diff12 = m[1] - m[2];
  const Batch sum34 = m[3] + m[4], diff34 = m[3] - m[4];
  o[0] = m[0] + sum12 + sum34;
  o[1] = xsimd::fma(two, diff34, diff12);
  o[2] = xsimd::fma(four, sum34, sum12);
  o[3] = xsimd::fma(eight, diff34, diff12) + m[5];
}

class BlockRunner {
 public:
  BlockRunner(const wg::Problem& p, const wg::Plan& plan, const wg::Args& args, int thread)
      : p_(p),
        plan_(plan),
        args_(args),
        tiles_w_(p.tiles_w()),
        v_(args.workspace + thread * plan.workspace_per_thread()),
        m_(v_ + plan.v_floats()) {}

  // Tiles [first, first + count), count <= plan.tiles_per_block.
  void run(Index first, Index count) {
    for (Index t = 0; t < count; ++t) transform_input(first + t, t);
    for (Index b = 0; b < plan_.blocks(); ++b) {
      multiply(b, count);
      for (Index t = 0; t < count; ++t) transform_output(first + t, t, b);
    }
  }

 private:
  float* v_at(Index point, Index t) const { return v_ + (point * plan_.tiles_per_block + t) * plan_.in_padded; }
  float* m_at(Index point, Index t) const { return m_ + (point * plan_.tiles_per_block + t) * kBlock; }

  void transform_input(Index tile, Index t) {
    const Index y0 = tile / tiles_w_ * 4 - p_.pad_h, x0 = tile % tiles_w_ * 4 - p_.pad_w;
    if (y0 >= 0 && y0 + 6 <= p_.in_h && x0 >= 0 && x0 + 6 <= p_.in_w) {
      transform_input_tile<true>(y0, x0, t);
    } else {
      transform_input_tile<false>(y0, x0, t);
    }
  }

  // The input tile at (y0, x0), its pixels outside the input zero (padding) unless Interior.
  template <bool Interior>
  void transform_input_tile(Index y0, Index x0, Index t) {
    for (Index c = 0; c < p_.in_c; c += kLanes) {
      const Index width = std::min(kLanes, p_.in_c - c);
      const auto load = [&](int i, int j) {
        const Index y = y0 + i, x = x0 + j;
        if (!Interior && (y < 0 || y >= p_.in_h || x < 0 || x >= p_.in_w)) return Batch(0.0f);
        const float* pixel = args_.input + (y * p_.in_w + x) * args_.input_stride + c;
        return width == kLanes ? Batch::load_unaligned(pixel) : load_partial(pixel, width);
      };
      // B^T d column by column, then (B^T d) B row by row.
      Batch rows[6][6];
#pragma GCC unroll 6
      for (int j = 0; j < 6; ++j) {
        const Batch column[6] = {load(0, j), load(1, j), load(2, j), load(3, j), load(4, j), load(5, j)};
        Batch out[6];
        input_rows(column, out);
#pragma GCC unroll 6
        for (int i = 0; i < 6; ++i) rows[i][j] = out[i];
      }
#pragma GCC unroll 6
      for (int i = 0; i < 6; ++i) {
        Batch out[6];
        input_rows(rows[i], out);
#pragma GCC unroll 6
        for (int j = 0; j < 6; ++j) out[j].store_aligned(v_at(i * 6 + j, t) + c);
      }
    }
  }

  // M[point][t][:width] = V[point][t][:] U[point][block b] for the block's tiles, every point.
  void multiply(Index b, Index count) {
    const Index width = plan_.block_width(b), vecs = width / kLanes;
    const int rows = rows_for(static_cast<int>(vecs));
    const Index groups = count / rows, rest = count % rows;
    const TileFunction whole = tile_functions[vecs - 1][rows - 1];
    const TileFunction partial = rest > 0 ? tile_functions[vecs - 1][rest - 1] : nullptr;
    TileEpilogue<float> e{};
    e.bias = args_.packed + plan_.zeros_offset();
    e.tail = kLanes;
    const Index a_offset[1] = {0};
    for (Index point = 0; point < kPoints; ++point) {
      const float* u[1] = {args_.packed + plan_.u_offset(point, b)};
      const float* a = v_at(point, 0);
      float* c = m_at(point, 0);
      if (groups > 0) whole(a, a_offset, u, 1, p_.in_c, plan_.in_padded, c, kBlock, groups, e);
      if (rest > 0)
        partial(a + groups * rows * plan_.in_padded, a_offset, u, 1, p_.in_c, plan_.in_padded,
                c + groups * rows * kBlock, kBlock, 1, e);
    }
  }

  void transform_output(Index tile, Index t, Index b) {
    const Index ty = tile / tiles_w_, tx = tile % tiles_w_;
    const Index rows_here = std::min<Index>(4, p_.out_h - ty * 4), cols_here = std::min<Index>(4, p_.out_w - tx * 4);
    const float* bias = args_.packed + plan_.bias_offset();
    const bool add_residual = args_.residual != nullptr;
    const Index first_channel = b * kBlock, end_channel = std::min(p_.out_c, first_channel + kBlock);
    for (Index c = first_channel; c < end_channel; c += kLanes) {
      const Index width = std::min(kLanes, p_.out_c - c);
      const Index within = c - first_channel;
      // A^T M column by column, then (A^T M) A row by row.
      Batch half[4][6];
#pragma GCC unroll 6
      for (int j = 0; j < 6; ++j) {
        Batch column[6];
#pragma GCC unroll 6
        for (int i = 0; i < 6; ++i) column[i] = Batch::load_aligned(m_at(i * 6 + j, t) + within);
        Batch out[4];
        output_rows(column, out);
#pragma GCC unroll 4
        for (int i = 0; i < 4; ++i) half[i][j] = out[i];
      }
      const Batch bias_vector = Batch::load_aligned(bias + c);
      // The direct kernel's pixel epilogue: residual, ReLU and the store of `width` lanes.
      TileEpilogue<float> e{};
      e.relu = args_.relu;
      e.tail = width;
      for (Index i = 0; i < rows_here; ++i) {
        Batch y[4];
        output_rows(half[i], y);
        const Index first_pixel = (ty * 4 + i) * p_.out_w + tx * 4;
        for (Index j = 0; j < cols_here; ++j) {
          const Index pixel = first_pixel + j;
          const Batch value[1] = {y[j] + bias_vector};
          store_pixel<1>(value, args_.output + pixel * args_.output_stride + c, add_residual,
                         add_residual ? args_.residual + pixel * args_.residual_stride + c : nullptr, e);
        }
      }
    }
  }

  const wg::Problem& p_;
  const wg::Plan& plan_;
  const wg::Args& args_;
  Index tiles_w_;
  float* v_;
  float* m_;
};

void conv(const wg::Problem& p, const wg::Plan& plan, const wg::Args& args, int threads) {
  const Index tiles = p.tiles(), blocks = brgemm::ceil_div(tiles, plan.tiles_per_block);
  parallel_region(threads, [&](int t, int nt) {
    BlockRunner runner(p, plan, args, t);
    const Index begin = blocks * t / nt, end = blocks * (t + 1) / nt;
    for (Index block = begin; block < end; ++block) {
      const Index first = block * plan.tiles_per_block;
      runner.run(first, std::min(plan.tiles_per_block, tiles - first));
    }
  });
}

bool winograd_applies(const ConvLayer& layer) { return wg::applies(layer, kMinChannels); }

std::size_t winograd_packed_floats(const ConvLayer& layer) {
  return static_cast<std::size_t>(wg::plan_of(layer, kBlocking).packed_floats());
}

void winograd_pack(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
  wg::pack(layer, kBlocking, weight, bias, packed);
}

std::size_t winograd_workspace_floats(const ConvLayer& layer, int num_threads) {
  return wg::workspace_floats(layer, kBlocking, num_threads);
}

void winograd_run(const ConvLayer& layer, const float* packed, const ConvTensors& tensors, float* workspace,
                  std::size_t workspace_floats, int num_threads) {
  const wg::Plan plan = wg::plan_of(layer, kBlocking);
  wg::Args args;
  if (!wg::prepare_run(layer, plan, packed, tensors, workspace, workspace_floats, num_threads, args)) return;
  conv(wg::problem_of(layer), plan, args, num_threads);
}

}  // namespace
}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA

// Defines kernels::VARIANT, the descriptor conv_implementation_list.cpp lists, from the entry
// points of namespace kernels::detail::ISA. VARIANT may be a macro (expanded first).
#define LASERNET_WINOGRAD_VARIANT_DESCRIPTOR(variant, features, isa) \
  LASERNET_WINOGRAD_VARIANT_DESCRIPTOR_EXPANDED(variant, features, isa)
#define LASERNET_WINOGRAD_VARIANT_DESCRIPTOR_EXPANDED(variant, features, isa) \
  namespace lasernet::kernels {                                               \
  extern const ConvImplementation variant;                                    \
  const ConvImplementation variant = {#variant,                               \
                                      Layout::kNhwc,                          \
                                      DType::kF32,                            \
                                      features,                               \
                                      detail::isa::winograd_applies,          \
                                      detail::isa::winograd_packed_floats,    \
                                      detail::isa::winograd_pack,             \
                                      detail::isa::winograd_workspace_floats, \
                                      detail::isa::winograd_run};             \
  }
LASERNET_WINOGRAD_VARIANT_DESCRIPTOR(LASERNET_WINOGRAD_VARIANT, LASERNET_WINOGRAD_FEATURES, LASERNET_GEMM_ISA)
