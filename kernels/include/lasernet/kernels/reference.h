#pragma once
// Plain, obviously-correct twins of the optimized kernels: straight loops, double accumulation,
// no blocking, no SIMD, no threads. Tests compare every optimized variant against these.

#include "lasernet/kernels/gemm.h"

namespace lasernet::kernels::reference {

void sgemm(const GemmArgs& args);

}  // namespace lasernet::kernels::reference
