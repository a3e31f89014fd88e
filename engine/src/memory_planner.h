#pragma once

#include <cstddef>
#include <vector>

namespace lasernet::engine {

// A tensor that needs arena memory from the step that first writes it to the last that reads it.
struct Lifetime {
  std::size_t bytes = 0;
  int first = 0, last = 0;  // inclusive step indices
};

struct ArenaPlan {
  std::vector<std::size_t> offsets;  // in bytes, multiples of the alignment
  std::size_t arena_bytes = 0;       // peak: the arena size
  std::size_t total_bytes = 0;       // what separate buffers for every tensor would take
};

// Greedy by size (TensorFlow Lite's arena planner does the same): largest tensors first, each at
// the lowest aligned offset that overlaps no placed tensor whose lifetime meets its own.
ArenaPlan plan_arena(const std::vector<Lifetime>& tensors, std::size_t alignment_bytes);

}  // namespace lasernet::engine
