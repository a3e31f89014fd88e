#pragma once

#include <cstdint>

namespace lasernet::bench {

// Runs `iterations` rounds of register-only FMAs with the widest vectors the CPU has and returns the
// number of floating-point operations done (2 per lane per FMA), for a peak-throughput reference.
std::int64_t peak_fma_flops(std::int64_t iterations);

}  // namespace lasernet::bench
