// The batch-reduce GEMM convolution of one ISA over NHWC activations, the way oneDNN's brgconv runs
// LaserNet. CMake compiles this file once per ISA (kernels/CMakeLists.txt) with that ISA's flags.
//
// An output tile is Rows pixels of one output row x Vecs vectors of output channels, held in
// registers through the whole reduction: over the kernel taps that fall inside the input, and over
// the input channels of each. The rows of a tap's A are the input itself (its pixels are
// input_stride floats apart, or stride_w of them for a strided convolution), so nothing is copied;
// B is the tap's weights, packed once. Bias, residual and ReLU are applied before the one store.
// A transposed convolution is the same reduction per output phase (output pixels x with the same
// x mod stride), whose taps read input pixels one apart.

#include <algorithm>
#include <array>
#include <cstdint>
#include <utility>
#include <xsimd/xsimd.hpp>

#include "brgemm_conv.h"
#include "parallel.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA {
namespace {

using Index = std::int64_t;

#if defined(LASERNET_GEMM_AVX512)
using Arch = xsimd::avx512f;
// 6 pixels x 4 vectors (64 channels): 24 accumulators and 4 B vectors of the 32 zmm registers; the
// A element is a broadcast memory operand of the FMA. 64 divides LaserNet's widths.
constexpr int kRows = 6;
constexpr int kVecs = 4;
#elif defined(LASERNET_GEMM_AVX2)
using Arch = xsimd::fma3<xsimd::avx2>;
// 6 pixels x 2 vectors (16 channels): 12 accumulators, 2 B vectors and 1 broadcast of the 16 ymm
// registers, enough independent FMA chains to cover two pipes of latency 4.
constexpr int kRows = 6;
constexpr int kVecs = 2;
#else
#error "define LASERNET_GEMM_AVX512 or LASERNET_GEMM_AVX2"
#endif

using Batch = xsimd::batch<float, Arch>;
constexpr Index kLanes = static_cast<Index>(Batch::size);
constexpr Index kBlock = kLanes * kVecs;
constexpr Index kLanesPerLine = 16;  // floats in a 64-byte cache line

Index ceil_div(Index a, Index b) { return (a + b - 1) / b; }
Index round_up(Index a, Index b) { return ceil_div(a, b) * b; }
// Division rounding toward negative infinity, for tap offsets left of the row's first pixel.
Index floor_div(Index a, Index b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

Index taps_of(const BrgemmConvProblem& p) { return p.kernel_h * p.kernel_w; }
Index blocks_of(const BrgemmConvProblem& p) { return ceil_div(p.out_c, kBlock); }
Index padded_channels(const BrgemmConvProblem& p) { return round_up(p.out_c, kLanes); }
Index block_offset(const BrgemmConvProblem& p, Index block) { return block * kBlock * taps_of(p) * p.in_c; }
Index bias_offset(const BrgemmConvProblem& p) { return taps_of(p) * p.in_c * padded_channels(p); }

struct TileEpilogue {
  const float* bias;      // padded to whole vectors
  const float* residual;  // at the tile's first pixel, or null
  Index residual_step;    // floats between the tile's pixels in the residual
  bool relu;
  Index tail;  // valid lanes of the last vector
};

// The tile's taps: A of tap t starts at a_base + a_offset[t] (its pixels a_step floats apart, its
// channels contiguous), B at b[t] ([k][Vecs * kLanes]).
template <int Rows, int Vecs>
[[gnu::hot]] void tile(const float* a_base, const Index* a_offset, const float* const* b, int taps, Index k,
                       Index a_step, float* c, Index c_step, const TileEpilogue& e) {
  // The residual and the output are touched only after the whole reduction: fetching their lines
  // now hides a miss to memory behind it.
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      if (e.residual != nullptr) __builtin_prefetch(e.residual + r * e.residual_step + v * kLanes, 0, 3);
      __builtin_prefetch(c + r * c_step + v * kLanes, 1, 3);
    }
  }
  Batch acc[Rows][Vecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) acc[r][v] = Batch(0.0f);
  // With one tap (a 1x1 convolution) no other tap reuses A from the cache, and its pixels are
  // read once from memory: the next tile's A, the Rows pixels after this tile's, is fetched one
  // line per row and 16 channels ahead of its use.
  const bool prefetch_next = taps == 1;
  for (int t = 0; t < taps; ++t) {
    const float* a = a_base + a_offset[t];
    const float* bp = b[t];
    for (Index i0 = 0; i0 < k; i0 += kLanesPerLine) {
      if (prefetch_next) {
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) __builtin_prefetch(a + (Rows + r) * a_step, 0, 3);
      }
      const Index end = i0 + kLanesPerLine < k ? i0 + kLanesPerLine : k;
      // The pixels' addresses as two bases (pixels 0 and 3) plus 0, 1 or 2 steps: four general
      // registers instead of one per pixel, which left GCC reloading an offset from the stack
      // on every k step of the AVX2 tile.
      const float* low = a;
      const float* high = Rows > 3 ? a + 3 * a_step : a;
      const Index step1 = a_step, step2 = 2 * a_step;
#pragma GCC unroll 2
      for (Index i = i0; i < end; ++i) {
        Batch bv[Vecs];
#pragma GCC unroll 4
        for (int v = 0; v < Vecs; ++v) bv[v] = Batch::load_aligned(bp + v * kLanes);
#pragma GCC unroll 16
        for (int r = 0; r < Rows; ++r) {
          const float* base = r < 3 ? low : high;
          const int within = r % 3;
          const Batch av(within == 0 ? *base : within == 1 ? base[step1] : base[step2]);
#pragma GCC unroll 4
          for (int v = 0; v < Vecs; ++v) acc[r][v] = xsimd::fma(av, bv[v], acc[r][v]);
        }
        ++low;
        ++high;
        bp += Vecs * kLanes;
      }
      a = low;
    }
  }
  const Batch zero(0.0f);
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    float* out = c + r * c_step;
    const float* res = e.residual != nullptr ? e.residual + r * e.residual_step : nullptr;
#pragma GCC unroll 4
    for (int v = 0; v < Vecs; ++v) {
      Batch value = acc[r][v] + Batch::load_aligned(e.bias + v * kLanes);
      if (v < Vecs - 1 || e.tail == kLanes) {
        if (res != nullptr) value += Batch::load_unaligned(res + v * kLanes);
        if (e.relu) value = xsimd::select(value < zero, zero, value);  // NaN stays NaN, as in PyTorch
        value.store_unaligned(out + v * kLanes);
      } else {
        // The last vector of a channel count that is not a whole number of vectors: the lanes past
        // it belong to the next pixel (or the neighbouring slice of a concatenation).
        alignas(64) float lanes[kLanes];
        value.store_aligned(lanes);
        for (Index l = 0; l < e.tail; ++l) {
          float x = lanes[l] + (res != nullptr ? res[v * kLanes + l] : 0.0f);
          if (e.relu && x < 0.0f) x = 0.0f;
          out[v * kLanes + l] = x;
        }
      }
    }
  }
}

using TileFunction = void (*)(const float*, const Index*, const float* const*, int, Index, Index, float*, Index,
                              const TileEpilogue&);

template <int Vecs, int... Rows>
constexpr auto tiles_of_width(std::integer_sequence<int, Rows...>) {
  return std::array<TileFunction, sizeof...(Rows)>{&tile<Rows + 1, Vecs>...};
}

template <int... Vecs>
constexpr auto tile_table(std::integer_sequence<int, Vecs...>) {
  return std::array<std::array<TileFunction, kRows>, sizeof...(Vecs)>{
      tiles_of_width<Vecs + 1>(std::make_integer_sequence<int, kRows>{})...};
}

// tile_functions[vecs - 1][rows - 1]
constexpr auto tile_functions = tile_table(std::make_integer_sequence<int, kVecs>{});

// One output phase of one output row: the output pixels first + j * out_step, j in [0, count), and
// the taps that reach them, each reading input pixel j * in_step + offset of a valid input row.
struct Phase {
  Index first = 0, count = 0, out_step = 1, in_step = 1;
};

struct RowTap {
  Index input_row, tap, column_offset;
};

class RowRunner {
 public:
  RowRunner(const BrgemmConvProblem& p, const BrgemmConvArgs& args) : p_(p), args_(args) {}

  // Output row oy, channel block `block`, output columns [x_begin, x_end).
  void run(Index oy, Index block, Index x_begin, Index x_end) {
    x_begin_ = x_begin;
    x_end_ = x_end;
    const Index channel0 = block * kBlock;
    const Index width = std::min(kBlock, padded_channels(p_) - channel0);
    const int vecs = static_cast<int>(width / kLanes);
    const Index real = std::min(width, p_.out_c - channel0);
    tail_ = real - (vecs - 1) * kLanes;
    vecs_ = vecs;
    channel0_ = channel0;
    b_block_ = args_.packed + block_offset(p_, block);
    collect_rows(oy);
    if (rows_ == 0) {
      run_without_taps(oy);
      return;
    }
    const Index phases = p_.transposed ? p_.stride_w : 1;
    for (Index phase = 0; phase < phases && phase < p_.out_w; ++phase) run_phase(oy, phase);
  }

 private:
  void collect_rows(Index oy) {
    rows_ = 0;
    for (Index ky = 0; ky < p_.kernel_h; ++ky) {
      Index iy;
      if (p_.transposed) {
        const Index t = oy + p_.pad_h - ky;
        if (t < 0 || t % p_.stride_h != 0) continue;
        iy = t / p_.stride_h;
      } else {
        iy = oy * p_.stride_h - p_.pad_h + ky;
      }
      if (iy < 0 || iy >= p_.in_h) continue;
      row_ky_[rows_] = ky;
      row_iy_[rows_] = iy;
      ++rows_;
    }
  }

  TileEpilogue epilogue_at(Index oy, Index ox) const {
    TileEpilogue e{args_.packed + bias_offset(p_) + channel0_, nullptr, 0, args_.relu, tail_};
    if (args_.residual != nullptr) {
      e.residual = args_.residual + (oy * p_.out_w + ox) * args_.residual_stride + channel0_;
    }
    return e;
  }

  float* output_at(Index oy, Index ox) const {
    return args_.output + (oy * p_.out_w + ox) * args_.output_stride + channel0_;
  }

  // A row that no tap reaches (a transposed convolution's padding rows): bias and epilogue only.
  void run_without_taps(Index oy) {
    for (Index ox = x_begin_; ox < x_end_; ++ox) {
      const TileEpilogue e = epilogue_at(oy, ox);
      tile_functions[vecs_ - 1][0](args_.input, nullptr, nullptr, 0, 0, 0, output_at(oy, ox), 0, e);
    }
  }

  void run_phase(Index oy, Index phase) {
    Phase ph;
    if (p_.transposed) {
      ph = {phase, ceil_div(p_.out_w - phase, p_.stride_w), p_.stride_w, 1};
    } else {
      ph = {0, p_.out_w, 1, p_.stride_w};
    }
    // The column taps of this phase and the input offset of each.
    Index kx_count = 0;
    for (Index kx = 0; kx < p_.kernel_w; ++kx) {
      Index offset;
      if (p_.transposed) {
        const Index t = phase + p_.pad_w - kx;
        if (((t % p_.stride_w) + p_.stride_w) % p_.stride_w != 0) continue;
        offset = floor_div(t, p_.stride_w);
      } else {
        offset = kx - p_.pad_w;
      }
      column_kx_[kx_count] = kx;
      column_offset_[kx_count] = offset;
      ++kx_count;
    }
    // This strip's pixels j (those with first + j * out_step in [x_begin, x_end)), and among them
    // those whose every column tap lies inside the input row.
    const Index strip_begin = std::max<Index>(0, ceil_div(std::max<Index>(x_begin_ - ph.first, 0), ph.out_step));
    const Index strip_end = std::min(ph.count, ceil_div(std::max<Index>(x_end_ - ph.first, 0), ph.out_step));
    Index interior_begin = strip_begin, interior_end = strip_end;
    for (Index t = 0; t < kx_count; ++t) {
      const Index d = column_offset_[t];
      interior_begin = std::max(interior_begin, ceil_div(std::max<Index>(-d, 0), ph.in_step));
      interior_end = std::min(interior_end, floor_div(p_.in_w - 1 - d, ph.in_step) + 1);
    }
    if (kx_count == 0) interior_begin = interior_end = 0;
    interior_end = std::max(interior_end, interior_begin);

    const Index ps = args_.input_stride;
    // A stride-1 convolution over a dense input reads, for one kernel row, the channels of
    // kernel_w neighbouring pixels: one run of kernel_w * in_c floats, as the packed weights of
    // that kernel row are one run of rows too. So each kernel row is one tap of that depth, which
    // keeps the tile in its inner loop three times longer (and the 5-channel first layer 15 deep).
    const bool merge_columns = !p_.transposed && p_.stride_w == 1 && ps == p_.in_c && kx_count == p_.kernel_w;
    int taps = 0;
    for (Index r = 0; r < rows_; ++r)
      for (Index t = 0; t < (merge_columns ? 1 : kx_count); ++t) {
        a_offset_[taps] = (row_iy_[r] * p_.in_w + column_offset_[t]) * ps;
        b_[taps] = b_block_ + (row_ky_[r] * p_.kernel_w + column_kx_[t]) * p_.in_c * vecs_ * kLanes;
        ++taps;
      }
    const Index depth = merge_columns ? p_.kernel_w * p_.in_c : p_.in_c;
    const Index a_step = ph.in_step * ps;
    const Index c_step = ph.out_step * args_.output_stride;
    for (Index j = interior_begin; j < interior_end; j += kRows) {
      const Index rows = std::min<Index>(kRows, interior_end - j);
      const Index ox = ph.first + j * ph.out_step;
      TileEpilogue e = epilogue_at(oy, ox);
      e.residual_step = ph.out_step * args_.residual_stride;
      tile_functions[vecs_ - 1][rows - 1](args_.input + j * a_step, a_offset_, b_, taps, depth, a_step,
                                          output_at(oy, ox), c_step, e);
    }
    for (Index j = strip_begin; j < strip_end; ++j) {
      if (j >= interior_begin && j < interior_end) continue;
      run_edge_pixel(oy, ph, j, kx_count);
    }
  }

  // A pixel some of whose taps fall in the padding: only the others are reduced.
  void run_edge_pixel(Index oy, const Phase& ph, Index j, Index kx_count) {
    const Index ps = args_.input_stride;
    Index offsets[kBrgemmMaxTaps];
    const float* b[kBrgemmMaxTaps];
    int taps = 0;
    for (Index r = 0; r < rows_; ++r)
      for (Index t = 0; t < kx_count; ++t) {
        const Index ix = j * ph.in_step + column_offset_[t];
        if (ix < 0 || ix >= p_.in_w) continue;
        offsets[taps] = (row_iy_[r] * p_.in_w + ix) * ps;
        b[taps] = b_block_ + (row_ky_[r] * p_.kernel_w + column_kx_[t]) * p_.in_c * vecs_ * kLanes;
        ++taps;
      }
    const Index ox = ph.first + j * ph.out_step;
    const TileEpilogue e = epilogue_at(oy, ox);
    tile_functions[vecs_ - 1][0](args_.input, offsets, b, taps, p_.in_c, 0, output_at(oy, ox), 0, e);
  }

  const BrgemmConvProblem& p_;
  const BrgemmConvArgs& args_;
  const float* b_block_ = nullptr;
  Index channel0_ = 0, tail_ = kLanes, x_begin_ = 0, x_end_ = 0;
  int vecs_ = kVecs;
  Index rows_ = 0;
  Index row_ky_[kBrgemmMaxTaps], row_iy_[kBrgemmMaxTaps];
  Index column_kx_[kBrgemmMaxTaps], column_offset_[kBrgemmMaxTaps];
  Index a_offset_[kBrgemmMaxTaps];
  const float* b_[kBrgemmMaxTaps];
};

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(bias_offset(p) + padded_channels(p));
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  const Index taps = taps_of(p);
  std::fill(packed, packed + brgemm_packed_floats(p), 0.0f);
  for (Index block = 0; block < blocks_of(p); ++block) {
    const Index channel0 = block * kBlock;
    const Index width = std::min(kBlock, padded_channels(p) - channel0);
    float* out = packed + block_offset(p, block);
    for (Index tap = 0; tap < taps; ++tap)
      for (Index ci = 0; ci < p.in_c; ++ci)
        for (Index n = 0; n < width && channel0 + n < p.out_c; ++n) {
          const Index co = channel0 + n;
          const Index source = p.transposed ? (ci * p.out_c + co) * taps + tap : (co * p.in_c + ci) * taps + tap;
          out[(tap * p.in_c + ci) * width + n] = weight[source];
        }
  }
  if (bias != nullptr) std::copy(bias, bias + p.out_c, packed + bias_offset(p));
}

// Output columns per strip: the input rows that one output row of a strip reads (kernel_h rows of
// the strip's pixels) take at most this much of the L2 cache, which keeps them there for the next
// output row, which reads all but one of them again; the rest of the L2 holds a block's weights.
constexpr Index kStripInputBytes = 512 * 1024;

Index strip_width(const BrgemmConvProblem& p) {
  const Index bytes_per_column =
      p.kernel_h * p.in_c * static_cast<Index>(sizeof(float)) * (p.transposed ? 1 : p.stride_w);
  const Index widest = std::max<Index>(kRows * 8, kStripInputBytes / std::max<Index>(bytes_per_column, 1));
  const Index strips = ceil_div(p.out_w, widest);
  return round_up(ceil_div(p.out_w, strips), kRows);
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  const Index blocks = blocks_of(p);
  const Index strip = strip_width(p), strips = ceil_div(p.out_w, strip);
  // Strips, then rows, then channel blocks, in contiguous ranges per thread: each thread streams
  // its own input rows, and every output element is reduced in the same order whatever the thread
  // count.
  detail::parallel_region(threads, [&](int t, int nt) {
    RowRunner runner(p, args);
    const Index items = strips * p.out_h * blocks;
    const Index begin = items * t / nt, end = items * (t + 1) / nt;
    for (Index item = begin; item < end; ++item) {
      const Index s = item / (p.out_h * blocks), oy = item / blocks % p.out_h;
      runner.run(oy, item % blocks, s * strip, std::min(p.out_w, (s + 1) * strip));
    }
  });
}

}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA
