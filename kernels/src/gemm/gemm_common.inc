// Types and helpers every per-ISA GEMM translation unit shares, included (like gemm_driver.inc)
// inside its anonymous namespace so each ISA gets a private copy.

using Index = std::int64_t;

// The streams and copies below run once per k step inside the micro-kernel's FMA loop, so they are
// forced inline: GCC at -O2 (RelWithDebInfo) would call them (docs/performance.md, "Figures behind choices in the
// code").

inline Index min_index(Index a, Index b) { return a < b ? a : b; }
inline Index ceil_div(Index a, Index b) { return (a + b - 1) / b; }

// The cache lines of `rows` row segments of `row_bytes` bytes each, `stride` bytes apart, handed
// out one at a time. Addresses are generated as they are taken: a list written first would be one
// more stream of stores and loads beside the GEMM's own (docs/performance.md, "Figures behind
// choices in the GEMM code").
class LineStream {
 public:
  LineStream() = default;
  LineStream(const void* first_row, Index rows, Index row_bytes, Index stride)
      : row_(static_cast<const char*>(first_row)),
        rows_(row_bytes > 0 ? rows : 0),
        row_bytes_(row_bytes),
        stride_(stride) {
    if (rows_ > 0) start_row();
  }
  bool done() const { return rows_ <= 0; }
  // At least as many lines as the stream holds (a segment that starts mid-line spans one more).
  Index line_bound() const { return rows_ > 0 ? rows_ * (row_bytes_ / 64 + 2) : 0; }
  [[gnu::always_inline]] const char* take() {
    const char* line = line_;
    line_ += 64;
    if (line_ > last_ && --rows_ > 0) {
      row_ += stride_;
      start_row();
    }
    return line;
  }

 private:
  static const char* line_of(const char* p) {
    return reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(p) & ~std::uintptr_t{63});
  }
  void start_row() {
    line_ = line_of(row_);
    last_ = line_of(row_ + row_bytes_ - 1);
  }
  const char* row_ = nullptr;
  const char* line_ = nullptr;
  const char* last_ = nullptr;
  Index rows_ = 0, row_bytes_ = 0, stride_ = 0;
};

// The rows of B that a micro-kernel call multiplies, one per k step. A packed panel's rows follow
// each other `width` floats apart.
struct PackedRows {
  const float* row;
  Index width;
  [[gnu::always_inline]] const float* take() {
    const float* current = row;
    row += width;
    return current;
  }
};

// Tap p of a kernel_h x kernel_w window run over the input channels, in the order of the im2col
// matrix's rows: kx fastest, then ky, then the channel.
struct WindowTap {
  Index channel = 0, ky = 0, kx = 0;
  WindowTap() = default;
  WindowTap(Index p, Index kernel_h, Index kernel_w)
      : channel(p / (kernel_h * kernel_w)), ky(p % (kernel_h * kernel_w) / kernel_w), kx(p % kernel_w) {}
  // Steps to the next tap; true when that starts the next channel.
  bool next(Index kernel_h, Index kernel_w) {
    if (++kx < kernel_w) return false;
    kx = 0;
    if (++ky < kernel_h) return false;
    ky = 0;
    ++channel;
    return true;
  }
};

// Those of a stride-1 convolution read in place (shifted_rows_gemm.h): row p is the padded input
// `offsets[p]` floats past `base`. A table, not a walk over (channel, ky, kx): the walk's branches
// cost a quarter of the micro-kernel's rate on a 3x3 layer.
struct TapRows {
  const float* base;
  const Index* offsets;
  [[gnu::always_inline]] const float* take() { return base + *offsets++; }
};

// offsets[p] for taps p0 .. p0 + kc: channel planes, then ky padded rows, then kx columns. Rebuilt
// for every column block, so it walks the window instead of dividing per tap.
inline void tap_offsets(const ShiftedRowsSource& s, Index p0, Index kc, Index* offsets) {
  WindowTap tap(p0, s.kernel_h, s.kernel_w);
  for (Index p = 0; p < kc; ++p, tap.next(s.kernel_h, s.kernel_w)) {
    offsets[p] = tap.channel * s.plane() + tap.ky * s.padded_w + tap.kx;
  }
}

// Where the vectors of a kc x nc block of B go in the packed panel layout (panel-major, then k,
// then the panel's columns; nc a whole number of panels), taken in the block's row order, one
// vector of `lanes` floats at a time. Shared by the copies below, so that a micro-kernel can move
// the next block between its FMAs: as a phase of its own after each call, the packing cost a
// LaserNet-shaped SGEMM a tenth of its time.
class PanelWalk {
 public:
  PanelWalk() = default;
  PanelWalk(Index kc, Index nc, Index panel_width, Index lanes)
      : lanes_(lanes),
        remaining_(kc * nc / lanes),
        vectors_per_panel_row_(panel_width / lanes),
        panels_(nc / panel_width),
        vectors_left_(vectors_per_panel_row_),
        panels_left_(panels_),
        panel_step_(kc * panel_width - panel_width),
        row_step_(-(panels_ - 1) * kc * panel_width) {}
  Index remaining() const { return remaining_; }
  Index lanes() const { return lanes_; }
  Index destination() const { return destination_; }
  // Steps to the next vector; true when that starts the next row of the block.
  [[gnu::always_inline]] bool advance() {
    destination_ += lanes_, --remaining_;
    if (--vectors_left_ > 0) return false;
    vectors_left_ = vectors_per_panel_row_;
    if (--panels_left_ > 0) {
      destination_ += panel_step_;
      return false;
    }
    panels_left_ = panels_;
    destination_ += row_step_;
    return true;
  }

 private:
  Index lanes_ = 0, remaining_ = 0, vectors_per_panel_row_ = 0, panels_ = 0;
  Index vectors_left_ = 0, panels_left_ = 0, panel_step_ = 0, row_step_ = 0, destination_ = 0;
};

// Moves a block of row-major B into `pack`. Positions are offsets, never pointers past the block.
class PanelCopy {
 public:
  PanelCopy() = default;
  PanelCopy(const float* b, Index ldb, Index kc, Index nc, Index panel_width, Index lanes, float* pack)
      : b_(b), pack_(pack), walk_(kc, nc, panel_width, lanes), source_row_step_(ldb - nc) {}
  Index remaining() const { return walk_.remaining(); }
  // Move provides vector(source, destination) and zero(destination) for `lanes` floats.
  template <typename Move>
  [[gnu::always_inline]] void move_one() {
    Move::vector(b_ + source_, pack_ + walk_.destination());
    source_ += walk_.lanes();
    if (walk_.advance()) source_ += source_row_step_;
  }

 private:
  const float* b_ = nullptr;
  float* pack_ = nullptr;
  PanelWalk walk_;
  Index source_row_step_ = 0, source_ = 0;
};

// The same for a block of the im2col matrix of one convolution sample, read from the image: row
// kk = (channel, ky, kx) of the block, column q = output pixel (oy, ox). Needs out_w and the
// block's first column to be multiples of `lanes`, so that no vector straddles two output rows.
// Vectors whose taps all lie inside an input row (stride_w 1) are one load; those at the image's
// left and right borders, or with stride_w 2, are gathered tap by tap.
class Im2colCopy {
 public:
  Im2colCopy() = default;
  Im2colCopy(const Conv2dShape& shape, const float* input, Index p0, Index kc, Index j0, Index nc, Index panel_width,
             Index lanes, float* pack)
      : input_(input),
        pack_(pack),
        walk_(kc, nc, panel_width, lanes),
        in_h_(shape.in_h),
        in_w_(shape.in_w),
        out_w_(shape.out_w()),
        kernel_h_(shape.kernel_h),
        kernel_w_(shape.kernel_w),
        stride_h_(shape.stride_h),
        stride_w_(shape.stride_w),
        pad_h_(shape.pad_h),
        pad_w_(shape.pad_w),
        oy0_(j0 / out_w_),
        ox0_(j0 % out_w_),
        oy_(oy0_),
        ox_(ox0_),
        tap_(p0, kernel_h_, kernel_w_),
        plane_(tap_.channel * in_h_ * in_w_) {}
  Index remaining() const { return walk_.remaining(); }
  template <typename Move>
  [[gnu::always_inline]] void move_one() {
    const Index lanes = walk_.lanes();
    float* out = pack_ + walk_.destination();
    const Index iy = oy_ * stride_h_ - pad_h_ + tap_.ky;
    if (iy < 0 || iy >= in_h_) {
      Move::zero(out);
    } else {
      const float* row = input_ + plane_ + iy * in_w_;
      const Index ix0 = ox_ * stride_w_ - pad_w_ + tap_.kx;
      if (stride_w_ == 1 && ix0 >= 0 && ix0 + lanes <= in_w_) {
        Move::vector(row + ix0, out);
      } else {
        for (Index l = 0; l < lanes; ++l) {
          const Index ix = ix0 + l * stride_w_;
          out[l] = ix >= 0 && ix < in_w_ ? row[ix] : 0.0f;
        }
      }
    }
    ox_ += lanes;
    if (ox_ == out_w_) ox_ = 0, ++oy_;
    if (walk_.advance()) next_window_offset();
  }

 private:
  void next_window_offset() {
    oy_ = oy0_, ox_ = ox0_;
    if (tap_.next(kernel_h_, kernel_w_)) plane_ += in_h_ * in_w_;
  }

  const float* input_ = nullptr;
  float* pack_ = nullptr;
  PanelWalk walk_;
  Index in_h_ = 0, in_w_ = 0, out_w_ = 1, kernel_h_ = 1, kernel_w_ = 1, stride_h_ = 1, stride_w_ = 1;
  Index pad_h_ = 0, pad_w_ = 0;
  Index oy0_ = 0, ox0_ = 0, oy_ = 0, ox_ = 0;
  WindowTap tap_;
  Index plane_ = 0;  // tap_.channel's plane, kept because every move reads it
};

// The work a micro-kernel call does on the next block of B between its FMAs: prefetch its share
// of the block's lines, about one call ahead of their use, and, where the block allows it, move
// `copies` vectors of it into the packed layout. Spreading the reads of B over the FMAs hides
// memory latency when B is far larger than the caches and each packed element feeds only M
// multiply-adds (M = 64 for LaserNet's convolutions).
template <typename Copy>
struct NextBlockWork {
  LineStream lines;
  Index prefetches = 0;
  Copy copy;
  Index copies = 0;
};

// Cache blocking of the GEMM loop nest: an mc x kc block of A stays in L2 while the kc x NR panels
// of a packed kc x nc block of B are multiplied, each panel reused across the mc rows.
struct Blocking {
  Index mc = 0, nc = 0, kc = 0;
};

// Each ISA's two blockings. With more rows than one block holds, A is packed again for every
// column block, and a wide nc amortises that. When all of A fits one row block it is packed once
// and a B that the calls copy themselves (NextBlockWork) does better with a deep kc and a narrow
// nc: C is loaded and stored once per kc, and both B blocks stay in L2 beside A (measured on
// LaserNet's M = 64 and 128 shapes, docs/performance.md, "Figures behind choices in the code").
struct BlockingPlan {
  Blocking row_blocks;
  Blocking one_row_block;
};

inline Index round_up(Index v, Index multiple) { return (v + multiple - 1) / multiple * multiple; }

// Shrinks the blocks to the problem and evens out kc, so K = 600 with kc 256 runs as 3 x 200
// rather than 256 + 256 + 88 (a short last block wastes the C loads and stores of a whole pass).
inline Blocking blocking_for(const Blocking& base, Index m, Index n, Index k, Index mr, Index nr) {
  Blocking b;
  const Index k_blocks = k > 0 ? (k + base.kc - 1) / base.kc : 1;
  b.kc = k > 0 ? (k + k_blocks - 1) / k_blocks : 1;
  b.mc = round_up(m < base.mc ? (m > 0 ? m : 1) : base.mc, mr);
  b.nc = round_up(n < base.nc ? (n > 0 ? n : 1) : base.nc, nr);
  return b;
}

inline Index k_blocks(const Blocking& b, Index k) { return k > 0 ? (k + b.kc - 1) / b.kc : 1; }

// Each region is padded to 16 floats so every buffer starts 64-byte aligned. A's region holds an
// mc-row block for every k block, so a thread whose rows fit in one block packs A only once.
// round_up rather than kernels::round_up_to_alignment: an inline function shared with the baseline
// build could be emitted here with this unit's ISA flags and picked by the linker for every caller.
constexpr Index kLineFloats = static_cast<Index>(kAlignmentFloats);
inline Index a_pack_floats(const Blocking& b, Index k) { return round_up(b.mc * b.kc * k_blocks(b, k), kLineFloats); }
inline Index b_pack_floats(const Blocking& b) { return round_up(b.kc * b.nc, kLineFloats); }
inline Index edge_floats(Index mr, Index nr) { return round_up(mr * nr, kLineFloats); }
// Two B blocks: the one being multiplied and the next one, packed slice by slice meanwhile.
inline Index per_thread_workspace_floats(const Blocking& b, Index k, Index mr, Index nr) {
  return a_pack_floats(b, k) + 2 * b_pack_floats(b) + edge_floats(mr, nr);
}
