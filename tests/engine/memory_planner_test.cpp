#include "../../engine/src/memory_planner.h"

#include <gtest/gtest.h>

#include <random>

namespace lasernet::engine {
namespace {

TEST(MemoryPlanner, ReusesMemoryOfTensorsThatAreDead) {
  // A chain a -> b -> c: a and c never coexist, so c takes a's place; by hand 100 + 50 bytes.
  const ArenaPlan plan = plan_arena({{100, 0, 1}, {50, 1, 2}, {100, 2, 3}}, 1);
  EXPECT_EQ(plan.arena_bytes, 150u);
  EXPECT_EQ(plan.total_bytes, 250u);
  EXPECT_EQ(plan.offsets[0], plan.offsets[2]);
}

TEST(MemoryPlanner, RandomLifetimesNeverShareLiveMemory) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<Lifetime> tensors(1 + rng() % 40);
    for (Lifetime& t : tensors) {
      t.bytes = 1 + rng() % 1000;
      t.first = static_cast<int>(rng() % 50);
      t.last = t.first + static_cast<int>(rng() % 10);
    }
    const ArenaPlan plan = plan_arena(tensors, 16);
    // Brute force: every pair alive at one step occupies disjoint aligned ranges inside the arena.
    std::size_t busiest = 0;
    for (int step = 0; step < 60; ++step) {
      std::size_t live = 0;
      for (const Lifetime& t : tensors)
        if (t.first <= step && step <= t.last) live += (t.bytes + 15) / 16 * 16;
      busiest = std::max(busiest, live);
    }
    for (std::size_t i = 0; i < tensors.size(); ++i) {
      const std::size_t size_i = (tensors[i].bytes + 15) / 16 * 16;
      ASSERT_EQ(plan.offsets[i] % 16, 0u);
      ASSERT_LE(plan.offsets[i] + size_i, plan.arena_bytes);
      for (std::size_t j = 0; j < i; ++j) {
        if (tensors[i].last < tensors[j].first || tensors[j].last < tensors[i].first) continue;
        const std::size_t size_j = (tensors[j].bytes + 15) / 16 * 16;
        ASSERT_TRUE(plan.offsets[i] + size_i <= plan.offsets[j] || plan.offsets[j] + size_j <= plan.offsets[i])
            << "trial " << trial << ": tensors " << i << " and " << j << " overlap";
      }
    }
    // No plan can beat the busiest step; no sane plan exceeds separate buffers.
    EXPECT_GE(plan.arena_bytes, busiest);
    EXPECT_LE(plan.arena_bytes, plan.total_bytes);
  }
}

}  // namespace
}  // namespace lasernet::engine
