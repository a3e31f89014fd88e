// Types and helpers every per-ISA GEMM translation unit shares, included (like gemm_driver.inc)
// inside its anonymous namespace so each ISA gets a private copy.

using Index = std::int64_t;

inline Index min_index(Index a, Index b) { return a < b ? a : b; }
inline Index ceil_div(Index a, Index b) { return (a + b - 1) / b; }

// Cache lines a micro-kernel call prefetches while it multiplies: the slice of B the driver packs
// right after the call. Spreading the reads of the next block of B over the FMAs of the current one
// hides memory latency when B is far larger than the caches and each packed element feeds only M
// multiply-adds (M = 64 for LaserNet's convolutions).
struct LinePrefetch {
  const char* const* lines = nullptr;
  Index count = 0;
};

// Cache blocking of the GEMM loop nest: an mc x kc block of A stays in L2 while the kc x NR panels
// of a packed kc x nc block of B are multiplied, each panel staying in L1 across the mc rows.
struct Blocking {
  Index mc = 0, nc = 0, kc = 0;
};

inline Index round_up(Index v, Index multiple) {
  return (v + multiple - 1) / multiple * multiple;
}

// Shrinks the blocks to the problem and evens out kc, so K = 600 with kc 256 runs as 3 x 200
// rather than 256 + 256 + 88 (a short last block wastes the C loads and stores of a whole pass).
inline Blocking blocking_for(const Blocking& base, Index m, Index n, Index k,
                             Index mr, Index nr) {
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
inline Index a_pack_floats(const Blocking& b, Index k) { return round_up(b.mc * b.kc * k_blocks(b, k), 16); }
inline Index b_pack_floats(const Blocking& b) { return round_up(b.kc * b.nc, 16); }
inline Index edge_floats(Index mr, Index nr) { return round_up(mr * nr, 16); }
// Room for the line addresses of one prefetch slice (pointers stored in the float workspace).
constexpr Index kMaxPrefetchLines = 1024;
inline Index prefetch_list_floats() {
  return round_up(kMaxPrefetchLines * static_cast<Index>(sizeof(const char*) / sizeof(float)), 16);
}
// Two B blocks: the one being multiplied and the next one, packed slice by slice meanwhile.
inline Index per_thread_workspace_floats(const Blocking& b, Index k, Index mr, Index nr) {
  return a_pack_floats(b, k) + 2 * b_pack_floats(b) + edge_floats(mr, nr) + prefetch_list_floats();
}


