// Winograd F(4x4, 3x3) over fp32 NHWC activations for one ISA (winograd_f4x3.h has the algorithm).
// CMake compiles this file once per ISA with that ISA's flags, beside brgemm_f32_xsimd.cpp.
//
// Per thread, per block of kTilesPerBlock tiles (consecutive in row-major tile order, so that a
// tile's block and its place in it do not depend on the thread count): the input transform writes
// V[point][tile][channel] for the block, a GEMM per point multiplies V's rows by U's blocks of
// output channels into M[point][tile][channel], and the output transform reads a tile's 36 points
// per output-channel vector and stores its 4x4 pixels with the epilogue. V and M of one block stay
// in the L2 cache; U streams through it once per block.

#include <cstdint>
#include <cstring>
#include <xsimd/xsimd.hpp>

#include "conv/conv_variant.h"
#include "cpu/parallel.h"
#include "winograd/winograd_f4x3.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA::winograd_f4x3 {
namespace {

using detail::winograd::Args;
using detail::winograd::Blocking;
using detail::winograd::Index;
using detail::winograd::kPoints;
using detail::winograd::Problem;

#if defined(LASERNET_GEMM_AVX512)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_avx512
#define LASERNET_WINOGRAD_FEATURES kAvx512Features
using Arch = xsimd::avx512f;
// The GEMM's register tile: 6 tiles x 4 vectors (64 channels): 24 accumulators, the 6 broadcasts
// and a weight vector of the 32 zmm registers.
constexpr int kRows = 6;
#elif defined(LASERNET_GEMM_AVX2)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_avx2
#define LASERNET_WINOGRAD_FEATURES kAvx2Features
using Arch = xsimd::fma3<xsimd::avx2>;
// 3 tiles x 4 vectors (32 channels): 12 accumulators, 3 broadcasts and a weight vector of 16.
constexpr int kRows = 3;
#elif defined(LASERNET_GEMM_NEON)
#define LASERNET_WINOGRAD_VARIANT winograd_f32_4x4_neon
#define LASERNET_WINOGRAD_FEATURES kNeonFeatures
using Arch = xsimd::neon64;
// 5 tiles x 4 vectors (16 channels): 20 accumulators, 5 broadcasts and a weight vector of 32.
constexpr int kRows = 5;
#else
#error "define LASERNET_GEMM_AVX512, LASERNET_GEMM_AVX2 or LASERNET_GEMM_NEON"
#endif

using Batch = xsimd::batch<float, Arch>;
constexpr Index kLanes = static_cast<Index>(Batch::size);
constexpr int kVecs = 4;
constexpr Index kBlock = kVecs * kLanes;
constexpr Index kTilesPerBlock = kRows * 8;
constexpr Blocking kBlocking{kLanes, kBlock, kTilesPerBlock};

Index round_up(Index a, Index b) { return (a + b - 1) / b * b; }

// `count` (<= kLanes) floats from `p` into a vector, the rest zero.
inline Batch load_partial(const float* p, Index count) {
  alignas(64) float lanes[kLanes] = {};
  std::memcpy(lanes, p, static_cast<std::size_t>(count) * sizeof(float));
  return Batch::load_aligned(lanes);
}

inline void store_partial(const Batch& v, float* p, Index count) {
  alignas(64) float lanes[kLanes];
  v.store_aligned(lanes);
  std::memcpy(p, lanes, static_cast<std::size_t>(count) * sizeof(float));
}

// B^T x of six vectors (Lavin and Gray's F(4, 3) input transform, its rows as sums).
inline void input_rows(const Batch (&x)[6], Batch (&r)[6]) {
  const Batch four(4.0f), five(5.0f), two(2.0f);
  r[0] = xsimd::fma(four, x[0], xsimd::fnma(five, x[2], x[4]));
  r[1] = xsimd::fnma(four, x[1] + x[2], x[3] + x[4]);
  r[2] = xsimd::fma(four, x[1] - x[2], x[4] - x[3]);
  r[3] = xsimd::fma(two, x[3] - x[1], x[4] - x[2]);
  r[4] = xsimd::fma(two, x[1] - x[3], x[4] - x[2]);
  r[5] = xsimd::fma(four, x[1], xsimd::fnma(five, x[3], x[5]));
}

// A^T m of six vectors (the output transform's rows).
inline void output_rows(const Batch (&m)[6], Batch (&o)[4]) {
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
  BlockRunner(const Problem& p, const Args& args, int thread)
      : p_(p),
        args_(args),
        in_padded_(round_up(p.in_c, kLanes)),
        out_padded_(round_up(p.out_c, kBlock)),
        v_(args.workspace + thread * args.workspace_per_thread),
        m_(v_ + kPoints * kTilesPerBlock * in_padded_) {}

  // Tiles [first, first + count), count <= kTilesPerBlock.
  void run(Index first, Index count) {
    for (Index t = 0; t < count; ++t) transform_input(first + t, t);
    const Index blocks = out_padded_ / kBlock;
    for (Index point = 0; point < kPoints; ++point)
      for (Index block = 0; block < blocks; ++block) multiply(point, block, count);
    for (Index t = 0; t < count; ++t) transform_output(first + t, t);
  }

 private:
  float* v_at(Index point, Index t) const { return v_ + (point * kTilesPerBlock + t) * in_padded_; }
  float* m_at(Index point, Index t) const { return m_ + (point * kTilesPerBlock + t) * out_padded_; }

  void transform_input(Index tile, Index t) {
    const Index ty = tile / p_.tiles_w(), tx = tile % p_.tiles_w();
    const Index y0 = ty * 4 - p_.pad_h, x0 = tx * 4 - p_.pad_w;
    for (Index c = 0; c < in_padded_; c += kLanes) {
      const Index width = std::min(kLanes, p_.in_c - c);
      Batch d[6][6];
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          const Index y = y0 + i, x = x0 + j;
          if (y < 0 || y >= p_.in_h || x < 0 || x >= p_.in_w) {
            d[i][j] = Batch(0.0f);
            continue;
          }
          const float* pixel = args_.input + (y * p_.in_w + x) * args_.input_stride + c;
          d[i][j] = width == kLanes ? Batch::load_unaligned(pixel) : load_partial(pixel, width);
        }
      // B^T d column by column, then (B^T d) B row by row.
      Batch rows[6][6];
      for (int j = 0; j < 6; ++j) {
        const Batch column[6] = {d[0][j], d[1][j], d[2][j], d[3][j], d[4][j], d[5][j]};
        Batch out[6];
        input_rows(column, out);
        for (int i = 0; i < 6; ++i) rows[i][j] = out[i];
      }
      for (int i = 0; i < 6; ++i) {
        Batch out[6];
        input_rows(rows[i], out);
        for (int j = 0; j < 6; ++j) out[j].store_aligned(v_at(i * 6 + j, t) + c);
      }
    }
  }

  // M[point][t][block] = V[point][t][:] U[point][:][block] for the block's tiles, kRows at a time.
  void multiply(Index point, Index block, Index count) {
    const float* u = args_.packed + (point * (out_padded_ / kBlock) + block) * p_.in_c * kBlock;
    Index t = 0;
    for (; t + kRows <= count; t += kRows) rows<kRows>(point, block, t, u);
    switch (count - t) {
#define LASERNET_WINOGRAD_REST(n) \
  case n:                         \
    if constexpr (n < kRows) rows<n>(point, block, t, u); \
    break;
      LASERNET_WINOGRAD_REST(1)
      LASERNET_WINOGRAD_REST(2)
      LASERNET_WINOGRAD_REST(3)
      LASERNET_WINOGRAD_REST(4)
      LASERNET_WINOGRAD_REST(5)
#undef LASERNET_WINOGRAD_REST
      default:
        break;
    }
  }

  // Rows tiles: each of in_c steps broadcasts the Rows tiles' V first and streams the Vecs weight
  // vectors past them, one accumulator per tile and vector (the same order for any Rows).
  template <int Rows>
  [[gnu::always_inline]] void rows(Index point, Index block, Index t, const float* u) {
    Batch acc[Rows][kVecs];
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) acc[r][v] = Batch(0.0f);
    const float* a[Rows];
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r) a[r] = v_at(point, t + r);
    for (Index ci = 0; ci < p_.in_c; ++ci) {
      Batch broadcast[Rows];
#pragma GCC unroll 8
      for (int r = 0; r < Rows; ++r) broadcast[r] = Batch(a[r][ci]);
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) {
        const Batch w = Batch::load_aligned(u + ci * kBlock + v * kLanes);
#pragma GCC unroll 8
        for (int r = 0; r < Rows; ++r) acc[r][v] = xsimd::fma(broadcast[r], w, acc[r][v]);
      }
    }
#pragma GCC unroll 8
    for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) acc[r][v].store_aligned(m_at(point, t + r) + block * kBlock + v * kLanes);
  }

  void transform_output(Index tile, Index t) {
    const Index ty = tile / p_.tiles_w(), tx = tile % p_.tiles_w();
    const Index rows_here = std::min<Index>(4, p_.out_h - ty * 4), cols_here = std::min<Index>(4, p_.out_w - tx * 4);
    const float* bias = args_.packed + kPoints * p_.in_c * out_padded_;
    const Batch zero(0.0f);
    for (Index c = 0; c < p_.out_c; c += kLanes) {
      const Index width = std::min(kLanes, p_.out_c - c);
      // A^T M column by column, then (A^T M) A row by row.
      Batch half[4][6];
      for (int j = 0; j < 6; ++j) {
        Batch column[6];
        for (int i = 0; i < 6; ++i) column[i] = Batch::load_aligned(m_at(i * 6 + j, t) + c);
        Batch out[4];
        output_rows(column, out);
        for (int i = 0; i < 4; ++i) half[i][j] = out[i];
      }
      const Batch b = Batch::load_aligned(bias + c);
      for (Index i = 0; i < rows_here; ++i) {
        Batch y[4];
        output_rows(half[i], y);
        for (Index j = 0; j < cols_here; ++j) {
          const Index pixel = (ty * 4 + i) * p_.out_w + tx * 4 + j;
          Batch value = y[j] + b;
          if (args_.residual != nullptr) {
            const float* res = args_.residual + pixel * args_.residual_stride + c;
            value += width == kLanes ? Batch::load_unaligned(res) : load_partial(res, width);
          }
          if (args_.relu) value = xsimd::select(value < zero, zero, value);  // NaN stays NaN, as in PyTorch
          float* out = args_.output + pixel * args_.output_stride + c;
          if (width == kLanes) {
            value.store_unaligned(out);
          } else {
            store_partial(value, out, width);
          }
        }
      }
    }
  }

  const Problem& p_;
  const Args& args_;
  Index in_padded_, out_padded_;
  float* v_;
  float* m_;
};

void conv(const Problem& p, const Args& args, int threads) {
  const Index tiles = p.tiles(), blocks = (tiles + kTilesPerBlock - 1) / kTilesPerBlock;
  detail::parallel_region(threads, [&](int t, int nt) {
    BlockRunner runner(p, args, t);
    const Index begin = blocks * t / nt, end = blocks * (t + 1) / nt;
    for (Index block = begin; block < end; ++block) {
      const Index first = block * kTilesPerBlock;
      runner.run(first, std::min(kTilesPerBlock, tiles - first));
    }
  });
}

std::size_t packed_floats(const ConvLayer& layer) { return winograd::packed_floats(layer, kBlocking); }

void pack(const ConvLayer& layer, const float* weight, const float* bias, float* packed) {
  winograd::pack(layer, kBlocking, weight, bias, packed);
}

std::size_t workspace_floats(const ConvLayer& layer, int num_threads) {
  return winograd::workspace_floats(layer, kBlocking, num_threads);
}

void run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float* workspace,
         std::size_t workspace_floats_given, int num_threads) {
  Args args;
  if (!winograd::prepare_run(layer, kBlocking, packed, t, workspace, workspace_floats_given, num_threads, args)) return;
  conv(winograd::problem_of(layer), args, num_threads);
}

}  // namespace
}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA::winograd_f4x3

#define LASERNET_WINOGRAD_DESCRIPTOR(variant, features, isa)                                               \
  namespace lasernet::kernels {                                                                             \
  extern const ConvImplementation variant;                                                                  \
  const ConvImplementation variant = {#variant,                                                             \
                                      Layout::kNhwc,                                                        \
                                      DType::kF32,                                                          \
                                      features,                                                             \
                                      detail::winograd::applies,                                            \
                                      detail::isa::winograd_f4x3::packed_floats,                            \
                                      detail::isa::winograd_f4x3::pack,                                     \
                                      detail::isa::winograd_f4x3::workspace_floats,                         \
                                      detail::isa::winograd_f4x3::run};                                     \
  }
#define LASERNET_WINOGRAD_DESCRIPTOR_EXPANDED(variant, features, isa) LASERNET_WINOGRAD_DESCRIPTOR(variant, features, isa)
LASERNET_WINOGRAD_DESCRIPTOR_EXPANDED(LASERNET_WINOGRAD_VARIANT, LASERNET_WINOGRAD_FEATURES, LASERNET_GEMM_ISA)
