#pragma once

#include <omp.h>

#include <cstdint>

namespace lasernet::kernels::detail {

// libgomp caches thread teams of two or more but allocates and frees one for every region that
// runs on a single thread; the inference hot path must not allocate, so one thread runs inline.
template <typename Body>
void parallel_region(int threads, Body&& body) {
  if (threads <= 1) {
    body(0, 1);
    return;
  }
#pragma omp parallel num_threads(threads)
  body(omp_get_thread_num(), omp_get_num_threads());
}

// [0, count) in contiguous blocks, one per thread (OpenMP's schedule(static) partition).
template <typename Body>
void parallel_for(int threads, std::int64_t count, Body&& body) {
  parallel_region(threads, [&](int t, int nt) {
    const std::int64_t begin = count * t / nt, end = count * (t + 1) / nt;
    for (std::int64_t i = begin; i < end; ++i) body(i);
  });
}

}  // namespace lasernet::kernels::detail
