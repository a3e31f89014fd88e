// Register-tiled micro-kernel written with xsimd: a Rows x (kVecs * lanes) tile of C held in
// registers across the whole kc loop, one broadcast of A per row and one load of B per vector per k.
// Included inside an anonymous namespace of a per-ISA translation unit, after <xsimd/xsimd.hpp>
// and with `using Arch`, `kVecs`, `kMr` and `kNr` defined.

using Batch = xsimd::batch<float, Arch>;
static_assert(kNr == kVecs * static_cast<int>(Batch::size), "kNr must be a whole number of vectors");
// The unit in which calls move the next block of B (NextBlockWork::copy).
constexpr Index kCopyLanes = static_cast<Index>(Batch::size);
struct VectorMove {
  [[gnu::always_inline]] static void vector(const float* source, float* destination) {
    Batch::load_unaligned(source).store_aligned(destination);
  }
  [[gnu::always_inline]] static void zero(float* destination) { Batch(0.0f).store_aligned(destination); }
};

// BRows hands out B's row for each k step: PackedRows or TapRows.
template <int Rows, typename Copy, typename BRows>
void micro_kernel(Index kc, const float* ap, BRows b_rows, float* c, Index ldc, bool accumulate,
                  NextBlockWork<Copy>& work) {
  constexpr int kLanes = static_cast<int>(Batch::size);
  // Every loop over the tile is unrolled by pragma, not left to -O3: the accumulators stay in
  // registers only when all of them are, which GCC at -O2 does not do by itself.
  Batch acc[Rows][kVecs];
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r)
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) acc[r][v] = Batch(0.0f);
  const auto step = [&]() __attribute__((always_inline)) {
    Batch b[kVecs];
    const float* bp = b_rows.take();
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) b[v] = Batch::load_unaligned(bp + v * kLanes);
#pragma GCC unroll 16
    for (int r = 0; r < Rows; ++r) {
      const Batch a(ap[r]);
#pragma GCC unroll 4
      for (int v = 0; v < kVecs; ++v) acc[r][v] = xsimd::fma(a, b[v], acc[r][v]);
    }
    ap += kMr;
  };
  // The tile of C is touched only at the end of the call, so fetching it first hides its latency
  // (its rows are ldc apart and may alias in the cache); a store miss there would stall the call.
  for (int r = 0; r < Rows; ++r) {
    for (int v = 0; v < kVecs; ++v) __builtin_prefetch(c + r * ldc + v * kLanes, 0, 3);
    __builtin_prefetch(c + r * ldc + kNr - 1, 0, 3);
  }
  // Local copies let the streams' state live in registers.
  LineStream lines = work.lines;
  Copy copy = work.copy;
  const Index prefetches = work.prefetches, copies = work.copies;
  const Index interleaved = min_index(kc, prefetches > copies ? prefetches : copies);
  const auto move_one = [&]() __attribute__((always_inline)) { copy.template move_one<VectorMove>(); };
  Index p = 0;
  for (; p < interleaved; ++p) {
    if (p < prefetches && !lines.done()) __builtin_prefetch(lines.take(), 0, 3);
    if (p < copies) move_one();
    step();
  }
  for (; p < kc; ++p) step();
  for (Index l = interleaved; l < prefetches && !lines.done(); ++l) __builtin_prefetch(lines.take(), 0, 3);
  for (Index m = interleaved; m < copies; ++m) move_one();
  work.lines = lines;
  work.copy = copy;
#pragma GCC unroll 16
  for (int r = 0; r < Rows; ++r) {
    float* row = c + r * ldc;
#pragma GCC unroll 4
    for (int v = 0; v < kVecs; ++v) {
      Batch out = acc[r][v];
      if (accumulate) out += Batch::load_unaligned(row + v * kLanes);
      out.store_unaligned(row + v * kLanes);
    }
  }
}
