// The loop nest of a stride-1 convolution GEMM over shifted rows of its padded input
// (shifted_rows_gemm.h), shared by every ISA like gemm_driver.inc and included after it. It is
// gemm_block without B's blocks: the micro-kernel reads B in place, so nothing is copied or
// packed, and a kc x nc block covers kc / (kernel_h x kernel_w) channels of about nc + a padded
// row of input each, which stay in L2 while every row block of A passes over them. It measured
// faster than packing the im2col matrix (Im2colCopy) on AVX2 (docs/performance.md, "Figures behind choices in the
// code").

// The deepest k block any ISA's blocking uses: its table of tap offsets lives on the stack.
constexpr Index kShiftedRowsMaxKc = 576;

// Calls visit(offset, pixel, count) for each run of valid output pixels among virtual columns
// [q0, q0 + width): `offset` is the run's first column within the tile, `pixel` its output pixel
// (oy * out_w + ox). The last kernel_w - 1 columns of every padded row are not pixels.
template <typename Visit>
void for_each_pixel_run(const ShiftedRowsSource& s, Index q0, Index width, Visit visit) {
  const Index row = s.padded_w, out_w = s.out_w(), end = min_index(q0 + width, s.virtual_columns());
  Index oy = q0 / row, x = q0 - oy * row;
  for (Index q = q0; q < end;) {
    if (x >= out_w) {
      q += row - x, x = 0, ++oy;
      continue;
    }
    const Index count = min_index(out_w - x, end - q);
    visit(q - q0, oy * out_w + x, count);
    q += count, x += count;
  }
}

// One tile of C: `rows` rows from i0, virtual columns [q0, q0 + kNr). A tile of pixels of one
// output row goes straight to C; one that crosses a row's discarded columns, or the end, is
// computed into `edge` and its pixel runs merged.
inline void shifted_rows_tile(const GemmArgs& g, const ShiftedRowsSource& s, Index kc, const float* ap,
                              const Index* offsets, Index q0, Index i0, Index rows, bool accumulate, float* edge) {
  const MicroKernel<PanelCopy, TapRows> kernel = micro_kernel_for_rows<PanelCopy, TapRows>(rows);
  NextBlockWork<PanelCopy> nothing_to_move;
  const TapRows b_rows{s.padded + q0, offsets};
  const Index oy = q0 / s.padded_w, x = q0 - oy * s.padded_w;
  float* c = g.c + i0 * g.ldc;
  if (x + kNr <= s.out_w()) {
    kernel(kc, ap, b_rows, c + oy * s.out_w() + x, g.ldc, accumulate, nothing_to_move);
    return;
  }
  kernel(kc, ap, b_rows, edge, kNr, false, nothing_to_move);
  for_each_pixel_run(s, q0, kNr, [&](Index offset, Index pixel, Index count) {
    merge_edge(edge + offset, rows, count, accumulate, c + pixel, g.ldc);
  });
}

// The part of C at rows [m0, m1) x virtual columns [n0, n1), computed by one thread.
inline void shifted_rows_block(const GemmArgs& g, const ShiftedRowsSource& s, Index m0, Index m1, Index n0, Index n1,
                               const Blocking& bl, float* a_pack, float* edge) {
  Index offsets[kShiftedRowsMaxKc];
  for (Index j0 = n0; j0 < n1; j0 += bl.nc) {
    const Index nc = min_index(bl.nc, n1 - j0);
    for (Index p0 = 0; p0 < g.k; p0 += bl.kc) {
      const Index kc = min_index(bl.kc, g.k - p0);
      const bool accumulate = p0 > 0, last_k = p0 + kc >= g.k;
      tap_offsets(s, p0, kc, offsets);
      for (Index i0 = m0; i0 < m1; i0 += bl.mc) {
        const Index mc = min_index(bl.mc, m1 - i0);
        const float* a = a_block(g, bl, m0, m1, j0 == n0, i0, mc, p0, kc, a_pack);
        for (Index jr = 0; jr < nc; jr += kNr) {
          for (Index ir = 0; ir < mc; ir += kMr) {
            shifted_rows_tile(g, s, kc, a + ir * kc, offsets, j0 + jr, i0 + ir, min_index(kMr, mc - ir), accumulate,
                              edge);
          }
          if (!last_k) continue;
          for_each_pixel_run(s, j0 + jr, min_index(kNr, nc - jr), [&](Index, Index pixel, Index count) {
            apply_epilogue(g.epilogue, i0, mc, pixel, count, g.c + i0 * g.ldc + pixel, g.ldc);
          });
        }
      }
    }
  }
}

inline Index shifted_rows_per_thread_floats(const Blocking& bl, Index k) {
  return a_pack_floats(bl, k) + edge_floats(kMr, kNr);
}

inline std::size_t shifted_rows_workspace(const Blocking& base, Index m, Index virtual_columns, Index k,
                                          int num_threads) {
  const Blocking bl = blocking_for(base, m, virtual_columns, k, kMr, kNr);
  return static_cast<std::size_t>(shifted_rows_per_thread_floats(bl, k)) *
         static_cast<std::size_t>(num_threads < 1 ? 1 : num_threads);
}

inline void run_shifted_rows_gemm(const GemmArgs& g, const ShiftedRowsSource& s, const Blocking& base, float* workspace,
                                  int num_threads) {
  const Index columns = s.virtual_columns();
  const Blocking bl = blocking_for(base, g.m, columns, g.k, kMr, kNr);
  const Index per_thread = shifted_rows_per_thread_floats(bl, g.k);
  const ThreadSplit split(g.m, columns, num_threads);
  detail::parallel_region(split.threads(), [&](const int t, const int nt) {
    const ThreadPart part = split.part(t, nt);
    float* a_pack = workspace + per_thread * t;
    if (!part.empty()) {
      shifted_rows_block(g, s, part.m0, part.m1, part.n0, part.n1, bl, a_pack, a_pack + a_pack_floats(bl, g.k));
    }
  });
}
