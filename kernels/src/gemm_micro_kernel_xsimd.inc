// Register-tiled micro-kernel written with xsimd: a Rows x (kVecs * lanes) tile of C held in
// registers across the whole kc loop, one broadcast of A per row and one load of B per vector per k.
// Included inside an anonymous namespace of a per-ISA translation unit, after <xsimd/xsimd.hpp>
// and with `using Arch`, `kVecs`, `kMr` and `kNr` defined.

using Batch = xsimd::batch<float, Arch>;
static_assert(kNr == kVecs * static_cast<int>(Batch::size), "kNr must be a whole number of vectors");

template <int Rows>
void micro_kernel(Index kc, const float* ap, const float* bp, float* c, Index ldc, bool accumulate,
                  const LinePrefetch& pf) {
  constexpr int kLanes = static_cast<int>(Batch::size);
  Batch acc[Rows][kVecs];
  for (int r = 0; r < Rows; ++r)
    for (int v = 0; v < kVecs; ++v) acc[r][v] = Batch(0.0f);
  const auto step = [&]() __attribute__((always_inline)) {
    Batch b[kVecs];
    for (int v = 0; v < kVecs; ++v) b[v] = Batch::load_aligned(bp + v * kLanes);
    for (int r = 0; r < Rows; ++r) {
      const Batch a(ap[r]);
      for (int v = 0; v < kVecs; ++v) acc[r][v] = xsimd::fma(a, b[v], acc[r][v]);
    }
    ap += kMr;
    bp += kNr;
  };
  // One line per k step keeps the prefetches spread between the FMAs; any left over go at the end.
  const Index spread = pf.count < kc ? pf.count : kc;
  Index p = 0;
  for (; p < spread; ++p) {
    __builtin_prefetch(pf.lines[p], 0, 3);
    step();
  }
  for (; p < kc; ++p) step();
  for (Index l = spread; l < pf.count; ++l) __builtin_prefetch(pf.lines[l], 0, 3);
  for (int r = 0; r < Rows; ++r) {
    float* row = c + r * ldc;
    for (int v = 0; v < kVecs; ++v) {
      Batch out = acc[r][v];
      if (accumulate) out += Batch::load_unaligned(row + v * kLanes);
      out.store_unaligned(row + v * kLanes);
    }
  }
}
