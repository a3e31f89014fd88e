// The BLIS-style loop nest shared by every ISA. Each ISA's translation unit includes
// gemm_common.inc, its micro-kernel and then this file inside an anonymous namespace, so every
// function here has internal linkage: the linker can never pick a copy compiled for AVX-512 when
// an AVX2 CPU calls it.
//
// The including file provides "parallel.h", <cstdint>, <cstring>, <utility>, "gemm_isa.h" and:
//   constexpr int kMr, kNr;                  the register tile
//   constexpr Index kCopyLanes;              the floats a call's copy moves at once
//   struct VectorMove;                       moves of kCopyLanes floats, for the copies
//   template <int Rows, typename Copy, typename BRows> void micro_kernel(Index kc, const float* ap,
//                                         BRows b_rows, float* c, Index ldc, bool accumulate,
//                                         NextBlockWork<Copy>& work);
// and passes its BlockingPlan to workspace_floats() and run_gemm().

// Packs rows [i0, i0+mc) x cols [p0, p0+kc) of op(A) into panels of kMr rows: panel-major, then k,
// then the kMr rows of that k contiguous. Missing rows of the last panel are zero.
inline void pack_a(const GemmArgs& g, Index i0, Index mc, Index p0, Index kc, float* dst) {
  for (Index ip = 0; ip < mc; ip += kMr) {
    const Index rows = min_index(kMr, mc - ip);
    for (Index p = 0; p < kc; ++p) {
      for (Index r = 0; r < rows; ++r) {
        const Index i = i0 + ip + r, kk = p0 + p;
        dst[r] = g.trans_a ? g.a[kk * g.lda + i] : g.a[i * g.lda + kk];
      }
      for (Index r = rows; r < kMr; ++r) dst[r] = 0.0f;
      dst += kMr;
    }
  }
}

// The packed mc x kc block of op(A) at rows i0, columns p0, for a thread whose rows start at m0 and
// end at m1. When they fit one row block, every k block stays packed in `a_pack` (a_pack_floats
// has room for them) and is packed on the thread's first column block only; otherwise the one
// block is packed again each time.
inline const float* a_block(const GemmArgs& g, const Blocking& bl, Index m0, Index m1, bool first_column_block,
                            Index i0, Index mc, Index p0, Index kc, float* a_pack) {
  if (m1 - m0 > bl.mc) {
    pack_a(g, i0, mc, p0, kc, a_pack);
    return a_pack;
  }
  float* block = a_pack + (p0 / bl.kc) * bl.mc * bl.kc;
  if (first_column_block) pack_a(g, i0, mc, p0, kc, block);
  return block;
}

// The valid `cols` columns of an edge tile, computed into `edge` (rows kNr floats apart), added to
// or written into C.
inline void merge_edge(const float* edge, Index rows, Index cols, bool accumulate, float* c, Index ldc) {
  for (Index r = 0; r < rows; ++r) {
    for (Index j = 0; j < cols; ++j) {
      c[r * ldc + j] = accumulate ? c[r * ldc + j] + edge[r * kNr + j] : edge[r * kNr + j];
    }
  }
}

// One kc x nc block of op(B), packed into nc / kNr panels: panel-major, then k, then kNr columns
// (zero past nc).
struct BBlock {
  Index j0 = 0, nc = 0, p0 = 0, kc = 0;
  Index elements() const { return kc * nc; }
};

// Zeroes the columns past nc of row p of the last panel.
inline void zero_panel_tail(const BBlock& blk, Index p, float* dst) {
  if (blk.nc % kNr == 0) return;
  float* pad = dst + (blk.nc / kNr) * blk.kc * kNr + p * kNr;
  for (Index c = blk.nc % kNr; c < kNr; ++c) pad[c] = 0.0f;
}

// op(B) stored in memory, as GemmArgs describes it.
struct DenseB {
  const GemmArgs& g;
};

// Packs elements [e0, e1) of block `blk`, numbered row-major (e = p * nc + j). Reading B in its own
// row order keeps the reads sequential, which matters when its leading dimension is a power of two:
// a panel's kc rows would then all fall into the same few cache sets.
inline void pack_b_elements(const DenseB& source, const BBlock& blk, Index e0, Index e1, float* dst) {
  const GemmArgs& g = source.g;
  const Index panel_floats = blk.kc * kNr;
  while (e0 < e1) {
    const Index p = e0 / blk.nc, row_end = min_index(e1, (p + 1) * blk.nc);
    const Index kk = blk.p0 + p, j_end = row_end - p * blk.nc;
    Index j = e0 - p * blk.nc;
    // Walk the row panel by panel with running pointers: this loop runs once per 48 floats on
    // every micro-kernel call, so it must not divide.
    Index in_panel = j % kNr;
    float* out = dst + (j / kNr) * panel_floats + p * kNr + in_panel;
    if (!g.trans_b) {
      const float* src = g.b + kk * g.ldb + blk.j0 + j;
      for (; in_panel == 0 && j + kNr <= j_end; j += kNr, src += kNr, out += panel_floats) {
        std::memcpy(out, src, sizeof(float) * kNr);  // fixed size: a few vector moves
      }
      while (j < j_end) {
        const Index count = min_index(kNr - in_panel, j_end - j);
        for (Index c = 0; c < count; ++c) out[c] = src[c];
        j += count, src += count;
        out += panel_floats - in_panel;
        in_panel = 0;
      }
    } else {
      while (j < j_end) {
        const Index count = min_index(kNr - in_panel, j_end - j);
        for (Index c = 0; c < count; ++c) out[c] = g.b[(blk.j0 + j + c) * g.ldb + kk];
        j += count;
        out += panel_floats - in_panel;
        in_panel = 0;
      }
    }
    if (row_end == (p + 1) * blk.nc) zero_panel_tail(blk, p, dst);
    e0 = row_end;
  }
}

// The im2col matrix of one convolution sample, read from the image as it is packed: row
// kk = (channel, ky, kx), column q = output pixel (oy, ox).
struct Im2colB {
  const Im2colSource& source;
};

// Writes `count` consecutive output pixels of one output row, from column ox on, for window
// offset (ky, kx) of `plane`: the taps that fall outside the padded input are zero.
inline void im2col_segment(const Conv2dShape& s, const float* plane, Index ky, Index kx, Index oy, Index ox,
                           Index count, float* out) {
  const Index iy = oy * s.stride_h - s.pad_h + ky, end = ox + count;
  if (iy < 0 || iy >= s.in_h) {
    std::memset(out, 0, sizeof(float) * static_cast<std::size_t>(count));
    return;
  }
  const float* row = plane + iy * s.in_w;
  // Columns x whose source ix = x * stride - pad + kx lies inside the row: [lo, hi).
  const Index shift = kx - s.pad_w;
  const Index first_inside = shift >= 0 ? 0 : (-shift + s.stride_w - 1) / s.stride_w;
  const Index past_inside = s.in_w - shift <= 0 ? 0 : (s.in_w - shift + s.stride_w - 1) / s.stride_w;
  const Index lo = first_inside < ox ? ox : (first_inside > end ? end : first_inside);
  const Index hi = past_inside < lo ? lo : (past_inside > end ? end : past_inside);
  for (Index x = ox; x < lo; ++x) out[x - ox] = 0.0f;
  // Only a non-empty run forms a pointer into the row: with every tap in the padding, row + lo +
  // shift may lie outside it.
  if (s.stride_w == 1 && hi > lo) {
    std::memcpy(out + (lo - ox), row + lo + shift, sizeof(float) * static_cast<std::size_t>(hi - lo));
  } else {
    for (Index x = lo; x < hi; ++x) out[x - ox] = row[x * s.stride_w + shift];
  }
  for (Index x = hi; x < end; ++x) out[x - ox] = 0.0f;
}

// Packs elements [e0, e1) of block `blk` straight from the image, so the im2col matrix (nine
// times the input for a 3x3 layer) is never written out and read back.
inline void pack_b_elements(const Im2colB& im2col, const BBlock& blk, Index e0, Index e1, float* dst) {
  const Conv2dShape& s = im2col.source.shape;
  const Index ow = s.out_w(), panel_floats = blk.kc * kNr;
  while (e0 < e1) {
    const Index p = e0 / blk.nc, row_end = min_index(e1, (p + 1) * blk.nc);
    const Index kk = blk.p0 + p, j_end = row_end - p * blk.nc;
    const WindowTap tap(kk, s.kernel_h, s.kernel_w);
    const float* plane = im2col.source.input + tap.channel * s.in_h * s.in_w;
    Index j = e0 - p * blk.nc;
    Index in_panel = j % kNr;
    float* panel = dst + (j / kNr) * panel_floats + p * kNr;
    // One division per row of the block; the walk below advances (oy, ox) and the panel pointer.
    Index oy = (blk.j0 + j) / ow, ox = (blk.j0 + j) - oy * ow;
    while (j < j_end) {
      const Index count = min_index(min_index(kNr - in_panel, ow - ox), j_end - j);
      im2col_segment(s, plane, tap.ky, tap.kx, oy, ox, count, panel + in_panel);
      j += count, ox += count, in_panel += count;
      if (ox == ow) ox = 0, ++oy;
      if (in_panel == kNr) panel += panel_floats, in_panel = 0;
    }
    if (row_end == (p + 1) * blk.nc) zero_panel_tail(blk, p, dst);
    e0 = row_end;
  }
}

// The cache lines of B under block `blk`. A transposed B is left to the hardware prefetcher: its
// packing reads columns, not lines.
inline LineStream block_lines(const DenseB& source, const BBlock& blk) {
  const GemmArgs& g = source.g;
  if (g.trans_b || blk.kc == 0) return LineStream{};
  return LineStream(g.b + blk.p0 * g.ldb + blk.j0, blk.kc, blk.nc * static_cast<Index>(sizeof(float)),
                    g.ldb * static_cast<Index>(sizeof(float)));
}

// The copy of block `blk` of a row-major B into `pack` that micro-kernel calls can do vector by
// vector, or an empty one when the block has a partial panel (its zero padding is left to
// pack_b_elements) or B is transposed.
inline PanelCopy block_copy(const DenseB& source, const BBlock& blk, Index lanes, float* pack) {
  const GemmArgs& g = source.g;
  if (g.trans_b || blk.kc == 0 || blk.nc % kNr != 0) return PanelCopy{};
  return PanelCopy(g.b + blk.p0 * g.ldb + blk.j0, g.ldb, blk.kc, blk.nc, kNr, lanes, pack);
}

// An im2col block's copy needs whole vectors within output rows; else (out_w not a multiple of the
// vector, or a partial panel) the block is left to pack_b_elements.
inline Im2colCopy block_copy(const Im2colB& im2col, const BBlock& blk, Index lanes, float* pack) {
  const Conv2dShape& s = im2col.source.shape;
  if (blk.kc == 0 || blk.nc % kNr != 0 || s.out_w() <= 0 || s.out_w() % lanes != 0 || blk.j0 % lanes != 0) {
    return Im2colCopy{};
  }
  return Im2colCopy(s, im2col.source.input, blk.p0, blk.kc, blk.j0, blk.nc, kNr, lanes, pack);
}

inline bool calls_copy(const DenseB& source) { return !source.g.trans_b; }
inline bool calls_copy(const Im2colB& im2col) { return im2col.source.shape.out_w() % kCopyLanes == 0; }

// The image under an im2col block is a small fraction of the block (each input value feeds
// kernel_h x kernel_w elements) and is re-read by neighbouring rows, so it stays in cache.
inline LineStream block_lines(const Im2colB&, const BBlock&) { return LineStream{}; }

template <typename Copy, typename BRows>
using MicroKernel = void (*)(Index, const float*, BRows, float*, Index, bool, NextBlockWork<Copy>&);

template <typename Copy, typename BRows, int... Rows>
struct MicroKernelTable {
  static constexpr MicroKernel<Copy, BRows> kernels[] = {&micro_kernel<Rows + 1, Copy, BRows>...};
};

template <typename Copy, typename BRows, int... Is>
constexpr const MicroKernel<Copy, BRows>* micro_kernels_for(std::integer_sequence<int, Is...>) {
  return MicroKernelTable<Copy, BRows, Is...>::kernels;
}

template <typename Copy, typename BRows>
MicroKernel<Copy, BRows> micro_kernel_for_rows(Index rows) {
  return micro_kernels_for<Copy, BRows>(std::make_integer_sequence<int, kMr>{})[rows - 1];
}

inline bool has_epilogue(const GemmEpilogue& e) { return e.bias != nullptr || e.residual != nullptr || e.relu; }

inline void apply_epilogue(const GemmEpilogue& e, Index i0, Index rows, Index j0, Index cols, float* c, Index ldc) {
  if (!has_epilogue(e)) return;
  for (Index r = 0; r < rows; ++r) {
    float* row = c + r * ldc;
    const float bias = e.bias != nullptr ? e.bias[i0 + r] : 0.0f;
    const float* res = e.residual != nullptr ? e.residual + (i0 + r) * e.ldr + j0 : nullptr;
    for (Index j = 0; j < cols; ++j) {
      float v = row[j] + bias;
      if (res != nullptr) v += res[j];
      if (e.relu && v < 0.0f) v = 0.0f;  // NaN stays NaN, as in PyTorch's relu
      row[j] = v;
    }
  }
}

// One tile of C: rows x cols at (i0, j0). Full-width tiles go straight to C; narrower ones are
// computed into `edge` (kMr x kNr) and the valid part is merged, so the micro-kernel never writes
// past C's columns.
template <typename Copy>
void compute_tile(const GemmArgs& g, Index kc, const float* ap, const float* bp, Index i0, Index rows, Index j0,
                  Index cols, bool accumulate, float* edge, NextBlockWork<Copy>& work) {
  float* c = g.c + i0 * g.ldc + j0;
  const MicroKernel<Copy, PackedRows> kernel = micro_kernel_for_rows<Copy, PackedRows>(rows);
  if (cols == kNr) {
    kernel(kc, ap, PackedRows{bp, kNr}, c, g.ldc, accumulate, work);
    return;
  }
  kernel(kc, ap, PackedRows{bp, kNr}, edge, kNr, false, work);
  merge_edge(edge, rows, cols, accumulate, c, g.ldc);
}

// The block after `blk` in this thread's order (all k blocks of a column block, then the next
// column block), or one with kc == 0 when `blk` is the last.
inline BBlock next_block(const BBlock& blk, Index n1, Index k, const Blocking& bl) {
  BBlock next = blk;
  if (blk.p0 + blk.kc < k) {
    next.p0 = blk.p0 + blk.kc;
  } else {
    next.j0 = blk.j0 + blk.nc;
    next.p0 = 0;
    if (next.j0 >= n1) return BBlock{};
  }
  next.kc = min_index(bl.kc, k - next.p0);
  next.nc = min_index(bl.nc, n1 - next.j0);
  return next;
}

struct ThreadBuffers {
  float* a_pack;
  float* b_pack[2];
  float* edge;
};

// The part of C at rows [m0, m1) x cols [n0, n1), computed by one thread with its own buffers.
// While one block of B is multiplied, the micro-kernel calls move the next one into the packed
// layout between their FMAs, from lines prefetched a call earlier; a block they cannot copy is
// packed one slice after every call instead. Either way the memory reads overlap the FMAs instead
// of forming a serial packing phase.
template <typename BSource>
void gemm_block(const GemmArgs& g, const BSource& source, Index m0, Index m1, Index n0, Index n1, const Blocking& bl,
                const ThreadBuffers& buf) {
  BBlock blk{n0, min_index(bl.nc, n1 - n0), 0, min_index(bl.kc, g.k)};
  pack_b_elements(source, blk, 0, blk.elements(), buf.b_pack[0]);
  for (int current = 0; blk.kc > 0; current ^= 1) {
    const BBlock next = next_block(blk, n1, g.k, bl);
    const float* b_pack = buf.b_pack[current];
    float* next_pack = buf.b_pack[current ^ 1];
    const Index calls = ceil_div(blk.nc, kNr) * ceil_div(m1 - m0, kMr);
    NextBlockWork<decltype(block_copy(source, next, kCopyLanes, next_pack))> work;
    work.lines = block_lines(source, next);
    work.copy = block_copy(source, next, kCopyLanes, next_pack);
    const Index prefetches_per_call = ceil_div(work.lines.line_bound(), calls);
    const Index vectors = work.copy.remaining();
    const bool copied_by_calls = vectors > 0;
    const bool accumulate = blk.p0 > 0, last_k = blk.p0 + blk.kc >= g.k;
    Index call = 0, packed = 0;
    for (Index i0 = m0; i0 < m1; i0 += bl.mc) {
      const Index mc = min_index(bl.mc, m1 - i0);
      const float* a_pack = a_block(g, bl, m0, m1, blk.j0 == n0, i0, mc, blk.p0, blk.kc, buf.a_pack);
      for (Index jr = 0; jr < blk.nc; jr += kNr) {
        const Index cols = min_index(kNr, blk.nc - jr);
        for (Index ir = 0; ir < mc; ir += kMr, ++call) {
          // The first call prefetches two calls' share, so that the stream stays a call ahead of
          // the copies, which read the lines the call before prefetched.
          work.prefetches = call == 0 ? 2 * prefetches_per_call : prefetches_per_call;
          work.copies = copied_by_calls ? vectors * (call + 1) / calls - vectors * call / calls : 0;
          compute_tile(g, blk.kc, a_pack + ir * blk.kc, b_pack + jr * blk.kc, i0 + ir, min_index(kMr, mc - ir),
                       blk.j0 + jr, cols, accumulate, buf.edge, work);
          if (!copied_by_calls) {
            // Slices end on panel boundaries so the packer copies whole panels rows.
            const Index slice_end =
                call + 1 == calls ? next.elements() : next.elements() * (call + 1) / calls / kNr * kNr;
            pack_b_elements(source, next, packed, slice_end, next_pack);
            packed = slice_end;
          }
        }
        if (last_k) {
          apply_epilogue(g.epilogue, i0, mc, blk.j0 + jr, cols, g.c + i0 * g.ldc + blk.j0 + jr, g.ldc);
        }
      }
    }
    blk = next;
  }
}

inline void zero_k_gemm(const GemmArgs& g, Index m0, Index m1, Index n0, Index n1) {
  for (Index i = m0; i < m1; ++i) {
    for (Index j = n0; j < n1; ++j) g.c[i * g.ldc + j] = 0.0f;
  }
  apply_epilogue(g.epilogue, m0, m1 - m0, n0, n1 - n0, g.c + m0 * g.ldc + n0, g.ldc);
}

// Room for whichever of the plan's blockings run_gemm picks.
inline std::size_t workspace_floats(const BlockingPlan& plan, Index m, Index n, Index k, int num_threads) {
  const Index wide = per_thread_workspace_floats(blocking_for(plan.row_blocks, m, n, k, kMr, kNr), k, kMr, kNr);
  const Index deep = per_thread_workspace_floats(blocking_for(plan.one_row_block, m, n, k, kMr, kNr), k, kMr, kNr);
  const Index per_thread = wide > deep ? wide : deep;
  return static_cast<std::size_t>(per_thread) * static_cast<std::size_t>(num_threads < 1 ? 1 : num_threads);
}

// One thread's part of an m x n C: rows [m0, m1) x columns [n0, n1).
struct ThreadPart {
  Index m0, m1, n0, n1;
  bool empty() const { return m0 >= m1 || n0 >= n1; }
};

// Threads take contiguous ranges of whole tiles along the longer dimension; each output element
// is computed by exactly one thread in a fixed order, so the thread count does not change bits.
struct ThreadSplit {
  ThreadSplit(Index m, Index n, int num_threads)
      : m_(m),
        n_(n),
        split_n_(ceil_div(n, kNr) >= ceil_div(m, kMr)),
        tiles_(split_n_ ? ceil_div(n, kNr) : ceil_div(m, kMr)),
        threads_(static_cast<int>(min_index(num_threads, tiles_))) {}
  int threads() const { return threads_; }
  ThreadPart part(int t, int nt) const {
    const Index tile0 = tiles_ * t / nt, tile1 = tiles_ * (t + 1) / nt;
    const Index unit = split_n_ ? kNr : kMr, extent = split_n_ ? n_ : m_;
    const Index lo = min_index(tile0 * unit, extent), hi = min_index(tile1 * unit, extent);
    return split_n_ ? ThreadPart{0, m_, lo, hi} : ThreadPart{lo, hi, 0, n_};
  }

 private:
  Index m_, n_;
  bool split_n_;
  Index tiles_;
  int threads_;
};

template <typename BSource>
void run_gemm(const GemmArgs& g, const BSource& source, const BlockingPlan& plan, float* workspace, int num_threads) {
  const bool one_row_block = g.m <= plan.one_row_block.mc && calls_copy(source);
  const Blocking bl = blocking_for(one_row_block ? plan.one_row_block : plan.row_blocks, g.m, g.n, g.k, kMr, kNr);
  const Index per_thread = per_thread_workspace_floats(bl, g.k, kMr, kNr);
  const ThreadSplit split(g.m, g.n, num_threads);
  detail::parallel_region(split.threads(), [&](const int t, const int nt) {
    const ThreadPart part = split.part(t, nt);
    float* mine = workspace + per_thread * t;
    ThreadBuffers buf;
    buf.a_pack = mine;
    buf.b_pack[0] = buf.a_pack + a_pack_floats(bl, g.k);
    buf.b_pack[1] = buf.b_pack[0] + b_pack_floats(bl);
    buf.edge = buf.b_pack[1] + b_pack_floats(bl);
    if (!part.empty()) {
      if (g.k == 0) {
        zero_k_gemm(g, part.m0, part.m1, part.n0, part.n1);
      } else {
        gemm_block(g, source, part.m0, part.m1, part.n0, part.n1, bl, buf);
      }
    }
  });
}
