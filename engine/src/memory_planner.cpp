#include "memory_planner.h"

#include <algorithm>
#include <numeric>

namespace lasernet::engine {

ArenaPlan plan_arena(const std::vector<Lifetime>& tensors, std::size_t alignment_bytes) {
  ArenaPlan plan;
  plan.offsets.assign(tensors.size(), 0);
  std::vector<std::size_t> sizes(tensors.size());
  for (std::size_t i = 0; i < tensors.size(); ++i) {
    sizes[i] = (tensors[i].bytes + alignment_bytes - 1) / alignment_bytes * alignment_bytes;
    plan.total_bytes += sizes[i];
  }
  std::vector<std::size_t> by_size(tensors.size());
  std::iota(by_size.begin(), by_size.end(), 0);
  // Ties broken by index, so the plan (and therefore every address) is the same on every run.
  std::stable_sort(by_size.begin(), by_size.end(), [&](std::size_t a, std::size_t b) { return sizes[a] > sizes[b]; });
  std::vector<std::size_t> placed;
  for (std::size_t t : by_size) {
    // Intervals taken by placed tensors alive at the same time, by offset.
    std::vector<std::pair<std::size_t, std::size_t>> taken;
    for (std::size_t p : placed)
      if (tensors[p].first <= tensors[t].last && tensors[t].first <= tensors[p].last)
        taken.emplace_back(plan.offsets[p], plan.offsets[p] + sizes[p]);
    std::sort(taken.begin(), taken.end());
    std::size_t offset = 0;
    for (const auto& [begin, end] : taken) {
      if (offset + sizes[t] <= begin) break;
      offset = std::max(offset, end);
    }
    plan.offsets[t] = offset;
    plan.arena_bytes = std::max(plan.arena_bytes, offset + sizes[t]);
    placed.push_back(t);
  }
  return plan;
}

}  // namespace lasernet::engine
