// kChains independent accumulators keep two FMA pipes busy: at least 2 x the FMA latency, and few
// enough that they and the two constants stay in registers (a spill would make this a load test).
// Included in an anonymous namespace of a per-ISA translation unit with `using Arch` and kChains
// defined.
std::int64_t fma_loop(std::int64_t iterations) {
  using Batch = xsimd::batch<float, Arch>;
  Batch acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = Batch(1.0f + 0.001f * static_cast<float>(i));
  const Batch mul(0.999999f), add(1e-7f);
  for (std::int64_t it = 0; it < iterations; ++it) {
    // Unrolled at any optimisation level: a loop over the array would keep it in memory.
#pragma GCC unroll 16
    for (int i = 0; i < kChains; ++i) acc[i] = xsimd::fma(acc[i], mul, add);
  }
  Batch sum(0.0f);
  for (int i = 0; i < kChains; ++i) sum += acc[i];
  volatile float sink = xsimd::hadd(sum);
  (void)sink;
  return iterations * kChains * static_cast<std::int64_t>(Batch::size) * 2;
}
