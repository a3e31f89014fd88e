#pragma once
// What every batch-reduce GEMM convolution shares whatever its element type and ISA: the packed
// weight layout, the walk over output rows, phases, interior tiles and edge pixels, the column
// strips, and the split over threads. A variant file (brgemm_f32_xsimd.cpp for fp32,
// brgemm_bf16_6x64_avx512_bf16.cpp for bf16, ...) supplies a Kernel:
//
//   using Input = ...;                   activation element of the input and the residual
//   kRows, kVecs, kLanes, kBlock         tile: kRows pixels x kVecs vectors of kLanes channels
//   int rows(int vecs)                   the pixels of a tile vecs vectors wide, at most kRows
//   Index units(Index channels)          4-byte packed units of `channels` input channels
//   bool merges_columns(Index in_c)      whether kernel_w * in_c channels may be one deep tap
//   kTapExtraRows                        rows of the kernel's own after each tap's weights (the
//                                        NEON int8 tile's weight sums), 0 for most
//   kChannelParameters                   fp32 arrays per output channel after the weights: 1, the
//                                        bias; 4 for int8, the bias, the accumulator's scale, the
//                                        residual's scale and the output's inverse scale
//   Tile tile(int vecs, int rows, DType output)
//
// Packed weights, in 4-byte units: per block of kBlock output channels, per tap, per unit of input
// channels (then kTapExtraRows more), one row of `width` (the block's padded channels) units; then
// the bias (and the scale), fp32, padded to whole vectors. The AArch64 MMLA tiles
// (neon_mmla_tile.h) order a tap's rows otherwise, two rows per 8 bytes of input channels as
// [output channel][8 bytes]; the driver reads only where each tap starts.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <utility>

#include "brgemm_conv.h"
#include "cpu/parallel.h"
#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels::detail::brgemm {

using Index = std::int64_t;

inline Index ceil_div(Index a, Index b) { return (a + b - 1) / b; }
inline Index round_up(Index a, Index b) { return ceil_div(a, b) * b; }
// Division rounding toward negative infinity, for tap offsets left of the row's first pixel.
inline Index floor_div(Index a, Index b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// What an int8 tile stores (x86's vpdpbusd and AArch64's SDOT / SMMLA tiles): u8 after a ReLU,
// s8 where the value can be negative, fp32 where the network's output or a non-int8 layer reads it.
enum class Int8Output { kU8, kS8, kF32 };

constexpr Index output_bytes(Int8Output out) { return out == Int8Output::kF32 ? 4 : 1; }

template <typename Input>
struct TileEpilogue {
  const float* bias;      // padded to whole vectors
  const Input* residual;  // at the tile's first pixel, or null
  Index residual_step;    // elements between the tile's pixels in the residual
  bool relu;
  Index tail;  // valid lanes of the last vector
  // int8 only, per channel: the accumulator's scale, the residual's scale and the output's
  // inverse scale; and whether the residual is s8 rather than u8.
  const float* scale = nullptr;
  const float* residual_scale = nullptr;
  const float* output_inverse_scale = nullptr;
  bool residual_signed = false;
};

// Fetches the first line of each of a tile's Rows output pixels (out_step bytes apart) and of
// its residual: they are touched only after the whole reduction, so fetching them first hides a
// miss to memory behind it.
template <int Rows, typename Input>
inline void prefetch_output_lines(const TileEpilogue<Input>& e, const char* out, Index out_step) {
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    if (e.residual != nullptr) __builtin_prefetch(e.residual + r * e.residual_step, 0, 3);
    __builtin_prefetch(out + r * out_step, 1, 3);
  }
}

// The tile's taps: A of tap t starts at a_base + a_offset[t] (its pixels a_step elements apart,
// its channels contiguous), B at b[t] (`depth` channels of rows of vecs * kLanes units). c is the
// tile's first output pixel; its pixels are c_step elements apart. A TileFunction runs `groups`
// such tiles, each Rows pixels after the one before in A, the output and the residual.
template <typename Input>
using TileFunction = void (*)(const Input* a_base, const Index* a_offset, const float* const* b, int taps, Index depth,
                              Index a_step, void* c, Index c_step, Index groups, const TileEpilogue<Input>& e);

// A kernel's TileFunction: its one-tile body Tile (inlined, but for the MMLA tiles) in a loop over
// the groups. One call per run of tiles, as oneDNN's brgemm loops over its M blocks, rather than
// one per tile: where the reduction is a few channels deep (the first layer and its 1x1
// projection) the call, its prologue and the driver's step cost a large share of the tile's work
// (docs/performance.md, "Figures behind choices in the code").
template <typename Input, int Rows, Index OutputBytes,
          void (*Tile)(const Input*, const Index*, const float* const*, int, Index, Index, void*, Index,
                       const TileEpilogue<Input>&)>
[[gnu::hot]] void grouped_tile(const Input* a_base, const Index* a_offset, const float* const* b, int taps, Index depth,
                               Index a_step, void* c, Index c_step, Index groups, const TileEpilogue<Input>& e) {
  TileEpilogue<Input> at = e;
  char* out = static_cast<char*>(c);
  for (Index g = 0; g < groups; ++g) {
    Tile(a_base, a_offset, b, taps, depth, a_step, out, c_step, at);
    a_base += Rows * a_step;
    out += Rows * c_step * OutputBytes;
    if (at.residual != nullptr) at.residual += Rows * e.residual_step;
  }
}

// The table [vecs - 1][rows - 1] of a tile template's instances: Tiles::template function<Rows,
// Vecs>() for Rows in [1, MaxRows] and Vecs in [1, MaxVecs], which a Kernel's tile() indexes.
template <typename Tiles, int Vecs, int... Rows>
constexpr auto tiles_of_width(std::integer_sequence<int, Rows...>) {
  return std::array<decltype(Tiles::template function<1, 1>()), sizeof...(Rows)>{
      Tiles::template function<Rows + 1, Vecs>()...};
}

template <typename Tiles, int MaxRows, int... Vecs>
constexpr auto tile_table(std::integer_sequence<int, Vecs...>) {
  return std::array<std::array<decltype(Tiles::template function<1, 1>()), MaxRows>, sizeof...(Vecs)>{
      tiles_of_width<Tiles, Vecs + 1>(std::make_integer_sequence<int, MaxRows>{})...};
}

template <typename Tiles, int MaxRows, int MaxVecs>
constexpr auto tile_table() {
  return tile_table<Tiles, MaxRows>(std::make_integer_sequence<int, MaxVecs>{});
}

template <typename Kernel>
struct PackedLayout {
  const BrgemmConvProblem& p;
  Index taps() const { return p.kernel_h * p.kernel_w; }
  Index blocks() const { return ceil_div(p.out_c, Kernel::kBlock); }
  Index padded_channels() const { return round_up(p.out_c, Kernel::kLanes); }
  Index tap_units() const { return Kernel::units(p.in_c); }
  Index tap_rows() const { return tap_units() + Kernel::kTapExtraRows; }
  Index block_offset(Index block) const { return block * Kernel::kBlock * taps() * tap_rows(); }
  Index bias_offset() const { return taps() * tap_rows() * padded_channels(); }
  // The k-th per-channel fp32 array after the weights (0: the bias).
  Index parameter_offset(int k) const { return bias_offset() + k * padded_channels(); }
  Index packed_units() const { return bias_offset() + Kernel::kChannelParameters * padded_channels(); }
  Index block_width(Index block) const { return std::min(Kernel::kBlock, padded_channels() - block * Kernel::kBlock); }
};

// Calls f(block_base, width, tap, ci, n, value) for every weight of every block: block_base is
// where the block's packed weights start and width its padded channels; the one place that knows
// the source layout ([out_c, in_c, kh, kw], or [in_c, out_c, kh, kw] transposed).
template <typename Kernel, typename F>
void for_each_weight(const BrgemmConvProblem& p, const float* weight, float* packed, F&& f) {
  const PackedLayout<Kernel> lay{p};
  const Index taps = lay.taps();
  for (Index block = 0; block < lay.blocks(); ++block) {
    const Index channel0 = block * Kernel::kBlock;
    const Index width = lay.block_width(block);
    float* block_base = packed + lay.block_offset(block);
    for (Index tap = 0; tap < taps; ++tap)
      for (Index ci = 0; ci < p.in_c; ++ci)
        for (Index n = 0; n < width && channel0 + n < p.out_c; ++n) {
          const Index co = channel0 + n;
          const Index source = p.transposed ? (ci * p.out_c + co) * taps + tap : (co * p.in_c + ci) * taps + tap;
          f(block_base, width, tap, ci, n, weight[source]);
        }
  }
}

// Calls store(unit_row, n, ci, value) for every weight of every block, where unit_row points at
// the start of the block's row of the weight's tap and unit, then copies the bias.
template <typename Kernel, typename Store>
void pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed, Store&& store) {
  const PackedLayout<Kernel> lay{p};
  const Index rows = lay.tap_rows();
  std::fill(packed, packed + lay.packed_units(), 0.0f);
  for_each_weight<Kernel>(p, weight, packed,
                          [&](float* block_base, Index width, Index tap, Index ci, Index n, float w) {
                            store(block_base + (tap * rows + Kernel::units(ci + 1) - 1) * width, n, ci, w);
                          });
  if (bias != nullptr) std::copy(bias, bias + p.out_c, packed + lay.bias_offset());
}

// The per-channel fp32 arrays of the int8 tiles after the bias: the accumulator's scale, the
// residual's scale (or zeros) and the output's inverse scale (or zeros).
template <typename Kernel>
void pack_int8_scales(const BrgemmConvProblem& p, const float* channel_scale, const float* residual_scale,
                      const float* output_scale, float* packed) {
  const PackedLayout<Kernel> layout{p};
  std::copy(channel_scale, channel_scale + p.out_c, packed + layout.parameter_offset(1));
  if (residual_scale != nullptr)
    std::copy(residual_scale, residual_scale + p.out_c, packed + layout.parameter_offset(2));
  // The inverse once here, as kernels::quantize's callers compute it, so that every quantizing
  // step rounds the same product.
  if (output_scale != nullptr)
    for (Index c = 0; c < p.out_c; ++c) packed[layout.parameter_offset(3) + c] = 1.0f / output_scale[c];
}

// The quadruple int8 tiles' packing (x86's vpdpbusd, AArch64's SDOT): each weight, an integer in
// [-127, 127] held as a float, is one s8 of its channel's quadruple (row i of a tap is
// [out channel][4]); then the bias and pack_int8_scales's arrays.
template <typename Kernel>
void pack_int8(const BrgemmConvProblem& p, const float* weight, const float* bias, const float* channel_scale,
               const float* residual_scale, const float* output_scale, float* packed) {
  pack<Kernel>(p, weight, bias, packed, [](float* row, Index n, Index ci, float w) {
    const auto q = static_cast<std::int8_t>(w);
    std::memcpy(reinterpret_cast<char*>(row) + n * 4 + ci % 4, &q, 1);
  });
  pack_int8_scales<Kernel>(p, channel_scale, residual_scale, output_scale, packed);
}

// One output phase of one output row: the output pixels first + j * out_step, j in [0, count), and
// the taps that reach them, each reading input pixel j * in_step + offset of a valid input row.
struct Phase {
  Index first = 0, count = 1, out_step = 1, in_step = 1;
};

template <typename Kernel>
class RowRunner {
  using Input = typename Kernel::Input;
  static constexpr Index kLanes = Kernel::kLanes;
  static constexpr Index kBlock = Kernel::kBlock;

 public:
  // `thread`'s tap tables are its slice of args.tap_tables.
  RowRunner(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int thread)
      : p_(p),
        args_(args),
        layout_{p},
        input_(static_cast<const Input*>(args.input)),
        residual_(static_cast<const Input*>(args.residual)),
        output_bytes_(static_cast<Index>(dtype_bytes(args.output_dtype))) {
    Index* tables = static_cast<Index*>(args.tap_tables) + thread * args.tap_table_entries;
    const Index taps = p.kernel_h * p.kernel_w;
    row_ky_ = tables;
    row_iy_ = row_ky_ + p.kernel_h;
    column_kx_ = row_iy_ + p.kernel_h;
    column_offset_ = column_kx_ + p.kernel_w;
    a_offset_ = column_offset_ + p.kernel_w;
    edge_offset_ = a_offset_ + taps;
    // Pointers are 8 bytes, as the entries are; nothing reads these entries as Index.
    b_ = reinterpret_cast<const float**>(edge_offset_ + taps);
    edge_b_ = b_ + taps;
  }

  // Output row oy, channel block `block`, output columns [x_begin, x_end).
  void run(Index oy, Index block, Index x_begin, Index x_end) {
    x_begin_ = x_begin;
    x_end_ = x_end;
    const Index channel0 = block * kBlock;
    const Index width = layout_.block_width(block);
    const int vecs = static_cast<int>(width / kLanes);
    const Index real = std::min(width, p_.out_c - channel0);
    tail_ = real - (vecs - 1) * kLanes;
    vecs_ = vecs;
    channel0_ = channel0;
    b_block_ = args_.packed + layout_.block_offset(block);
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

  TileEpilogue<Input> epilogue_at(Index oy, Index ox) const {
    TileEpilogue<Input> e{args_.packed + layout_.bias_offset() + channel0_, nullptr, 0, args_.relu, tail_};
    if (residual_ != nullptr) e.residual = residual_ + (oy * p_.out_w + ox) * args_.residual_stride + channel0_;
    if constexpr (Kernel::kChannelParameters > 1) {
      e.scale = args_.packed + layout_.parameter_offset(1) + channel0_;
      e.residual_scale = args_.packed + layout_.parameter_offset(2) + channel0_;
      e.output_inverse_scale = args_.packed + layout_.parameter_offset(3) + channel0_;
      e.residual_signed = args_.residual_dtype == DType::kS8;
    }
    return e;
  }

  void* output_at(Index oy, Index ox) const {
    return static_cast<char*>(args_.output) + ((oy * p_.out_w + ox) * args_.output_stride + channel0_) * output_bytes_;
  }

  TileFunction<Input> tile(Index rows) const { return Kernel::tile(vecs_, static_cast<int>(rows), args_.output_dtype); }

  const float* b_of(Index ky, Index kx) const {
    return b_block_ + (ky * p_.kernel_w + kx) * layout_.tap_rows() * vecs_ * kLanes;
  }

  // A row that no tap reaches (a transposed convolution's padding rows): bias and epilogue only.
  void run_without_taps(Index oy) {
    for (Index ox = x_begin_; ox < x_end_; ++ox) {
      const TileEpilogue<Input> e = epilogue_at(oy, ox);
      tile(1)(input_, nullptr, nullptr, 0, 0, 0, output_at(oy, ox), 0, 1, e);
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
    // kernel_w neighbouring pixels: one run of kernel_w * in_c elements, as the packed weights of
    // that kernel row are one run of rows too. So each kernel row is one tap of that depth, which
    // keeps the tile in its inner loop three times longer (and the 5-channel first layer 15 deep).
    const bool merge_columns = !p_.transposed && p_.stride_w == 1 && ps == p_.in_c && kx_count == p_.kernel_w &&
                               Kernel::merges_columns(p_.in_c);
    int taps = 0;
    for (Index r = 0; r < rows_; ++r)
      for (Index t = 0; t < (merge_columns ? 1 : kx_count); ++t) {
        a_offset_[taps] = (row_iy_[r] * p_.in_w + column_offset_[t]) * ps;
        b_[taps] = b_of(row_ky_[r], column_kx_[t]);
        ++taps;
      }
    const Index depth = merge_columns ? p_.kernel_w * p_.in_c : p_.in_c;
    const Index a_step = ph.in_step * ps;
    const Index c_step = ph.out_step * args_.output_stride;
    // The interior's whole tiles are one call (grouped_tile), then the rest of them one more.
    if (interior_begin < interior_end) {
      const Index tile_rows = Kernel::rows(vecs_);
      const Index ox = ph.first + interior_begin * ph.out_step;
      TileEpilogue<Input> e = epilogue_at(oy, ox);
      e.residual_step = ph.out_step * args_.residual_stride;
      const Index groups = (interior_end - interior_begin) / tile_rows;
      const Input* a = input_ + interior_begin * a_step;
      char* c = static_cast<char*>(output_at(oy, ox));
      if (groups > 0) tile(tile_rows)(a, a_offset_, b_, taps, depth, a_step, c, c_step, groups, e);
      const Index rest = interior_end - interior_begin - groups * tile_rows;
      if (rest > 0) {
        if (e.residual != nullptr) e.residual += groups * tile_rows * e.residual_step;
        tile(rest)(a + groups * tile_rows * a_step, a_offset_, b_, taps, depth, a_step,
                   c + groups * tile_rows * c_step * output_bytes_, c_step, 1, e);
      }
    }
    // Only the pixels outside the interior: a loop over the whole strip that skipped the interior
    // cost the 5-channel 1x1 layer a visible share of its time (docs/performance.md, "Figures
    // behind choices in the code").
    const Index left_end = std::min(std::max(interior_begin, strip_begin), strip_end);
    for (Index j = strip_begin; j < left_end; ++j) run_edge_pixel(oy, ph, j, kx_count);
    for (Index j = std::max(interior_end, left_end); j < strip_end; ++j) run_edge_pixel(oy, ph, j, kx_count);
  }

  // A pixel some of whose taps fall in the padding: only the others are reduced.
  void run_edge_pixel(Index oy, const Phase& ph, Index j, Index kx_count) {
    const Index ps = args_.input_stride;
    Index* const offsets = edge_offset_;
    const float** const b = edge_b_;
    int taps = 0;
    for (Index r = 0; r < rows_; ++r)
      for (Index t = 0; t < kx_count; ++t) {
        const Index ix = j * ph.in_step + column_offset_[t];
        if (ix < 0 || ix >= p_.in_w) continue;
        offsets[taps] = (row_iy_[r] * p_.in_w + ix) * ps;
        b[taps] = b_of(row_ky_[r], column_kx_[t]);
        ++taps;
      }
    const Index ox = ph.first + j * ph.out_step;
    const TileEpilogue<Input> e = epilogue_at(oy, ox);
    tile(1)(input_, offsets, b, taps, p_.in_c, 0, output_at(oy, ox), 0, 1, e);
  }

  const BrgemmConvProblem& p_;
  const BrgemmConvArgs& args_;
  const PackedLayout<Kernel> layout_;
  const Input* input_;
  const Input* residual_;
  Index output_bytes_;
  const float* b_block_ = nullptr;
  Index channel0_ = 0, tail_ = kLanes, x_begin_ = 0, x_end_ = 0;
  int vecs_ = Kernel::kVecs;
  Index rows_ = 0;
  // The kernel rows and columns that reach the current output row and phase, and their taps (the
  // interior's, then one edge pixel's).
  Index* row_ky_;
  Index* row_iy_;
  Index* column_kx_;
  Index* column_offset_;
  Index* a_offset_;
  Index* edge_offset_;
  const float** b_;
  const float** edge_b_;
};

// Output columns per strip: the input rows that one output row of a strip reads (kernel_h rows of
// the strip's pixels) take at most this much of the L2 cache, which keeps them there for the next
// output row, which reads all but one of them again; the rest of the L2 holds a block's weights.
// A pixel occupies input_stride elements' worth of cache lines, more than in_c where the input is
// a slice of a concatenation (LaserNet's extraction outputs are: 64 of 192 channels).
inline constexpr Index kStripInputBytes = 512 * 1024;

// And at most this many: a 1x1 layer seen as one row of every pixel (as_one_row) would otherwise be
// one or two strips, which are the work items the threads share.
inline constexpr Index kStripMaxColumns = 2048;

template <typename Kernel>
Index strip_width(const BrgemmConvProblem& p, const BrgemmConvArgs& args) {
  const Index bytes_per_column = p.kernel_h * std::max(p.in_c, args.input_stride) *
                                 static_cast<Index>(sizeof(typename Kernel::Input)) * (p.transposed ? 1 : p.stride_w);
  const Index widest = std::min(
      kStripMaxColumns, std::max<Index>(Kernel::kRows * 8, kStripInputBytes / std::max<Index>(bytes_per_column, 1)));
  const Index strips = ceil_div(p.out_w, widest);
  return round_up(ceil_div(p.out_w, strips), Kernel::kRows);
}

// A 1x1 convolution without padding whose rows map to rows (stride 1 down, in_w = out_w * stride_w
// across) reads input pixel stride_w * j for output pixel j of the whole image, row after row, as
// the layout puts each row right after the one before: so it is one row of out_h * out_w pixels.
// There its tiles run on across the image rows, and a row of 512 pixels no longer ends in a
// remainder tile of 2 nor costs a row's setup (docs/performance.md, "Figures behind choices in
// the code").
inline BrgemmConvProblem as_one_row(const BrgemmConvProblem& p) {
  const bool rows_are_one_run = !p.transposed && p.kernel_h == 1 && p.kernel_w == 1 && p.pad_h == 0 && p.pad_w == 0 &&
                                p.stride_h == 1 && p.in_h == p.out_h && p.in_w == p.out_w * p.stride_w;
  if (!rows_are_one_run) return p;
  BrgemmConvProblem row = p;
  row.in_h = row.out_h = 1;
  row.out_w = p.out_h * p.out_w;
  row.in_w = row.out_w * p.stride_w;
  return row;
}

template <typename Kernel>
void run(const BrgemmConvProblem& problem, const BrgemmConvArgs& args, int threads) {
  const BrgemmConvProblem p = as_one_row(problem);
  const Index blocks = PackedLayout<Kernel>{p}.blocks();
  const Index strip = strip_width<Kernel>(p, args), strips = ceil_div(p.out_w, strip);
  // Strips, then rows, then channel blocks, in contiguous ranges per thread: each thread streams
  // its own input rows, and every output element is reduced in the same order whatever the thread
  // count. The ranges share the columns evenly rather than the items: the last strip is
  // narrower (the 192-channel 3x3 layer at 64 x 256 is strips of 132 and 124 columns), and an
  // equal count of items would give one thread more columns than the other.
  const Index items_per_strip = p.out_h * blocks;
  const Index items = strips * items_per_strip;
  const Index columns = p.out_w * items_per_strip;  // the items' widths summed
  const auto first_item_from = [&](Index column) {
    const Index s = std::min(column / (strip * items_per_strip), strips - 1);
    const Index width = std::min(p.out_w, (s + 1) * strip) - s * strip;
    return s * items_per_strip + ceil_div(column - s * strip * items_per_strip, width);
  };
  detail::parallel_region(threads, [&](int t, int nt) {
    RowRunner<Kernel> runner(p, args, t);
    const Index begin = t == 0 ? 0 : first_item_from(columns * t / nt);
    const Index end = t + 1 == nt ? items : first_item_from(columns * (t + 1) / nt);
    for (Index item = begin; item < end; ++item) {
      const Index s = item / items_per_strip, oy = item / blocks % p.out_h;
      runner.run(oy, item % blocks, s * strip, std::min(p.out_w, (s + 1) * strip));
    }
  });
}

}  // namespace lasernet::kernels::detail::brgemm
