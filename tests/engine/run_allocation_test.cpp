// Counts every heap allocation the process makes while Network::run() executes. Lives in its own
// executable because it replaces the global allocation functions.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>
#include <string>

#include "../detector/synthetic_sweep.h"
#include "engine_test_support.h"
#include "lasernet/detector/detector.h"
#include "lasernet/engine/network.h"
#include "lasernet/kernels/conv_implementations.h"

// The replacements pair malloc with free on purpose; GCC cannot see that both sides are ours.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};
void note() {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

void* operator new(std::size_t n) {
  note();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  note();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(std::size_t n, std::align_val_t a) {
  note();
  if (void* p = std::aligned_alloc(
          static_cast<std::size_t>(a),
          (n + static_cast<std::size_t>(a) - 1) / static_cast<std::size_t>(a) * static_cast<std::size_t>(a)))
    return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

// C allocations too (OpenMP's runtime and aligned_alloc use them), through glibc's internal entry
// points. Sanitizer builds own malloc themselves, so there only C++ allocations are counted.
#if !defined(__SANITIZE_ADDRESS__)
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  note();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  note();
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) {
  note();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  note();
  *out = __libc_memalign(a, n);
  return *out ? 0 : ENOMEM;
}
}
#endif

namespace lasernet::engine {
namespace {

// Under each algorithm of the 3x3 layers: Winograd's transforms work in the prepared workspace too.
class RunAllocationByAlgorithm : public ::testing::TestWithParam<kernels::ConvAlgorithm> {
 protected:
  void SetUp() override { kernels::set_conv_algorithm(GetParam()); }
  void TearDown() override { kernels::set_conv_algorithm(kernels::ConvAlgorithm::kAuto); }
};

TEST_P(RunAllocationByAlgorithm, RunAllocatesNothingAfterPrepare) {
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()));
  net.prepare(16, 37, 2);
  const auto input = testing::random_input(5 * 16 * 37);
  std::vector<float> output(static_cast<std::size_t>(44 * 16 * 37));
  // Sanity: the counter sees allocations at all.
  counting = true;
  { std::vector<float> probe(10); }
  counting = false;
  ASSERT_GT(allocations.load(), 0);
  allocations = 0;
  counting = true;
  for (int threads : {1, 2, 1, 2}) net.run(input.data(), output.data(), threads);
  counting = false;
  EXPECT_EQ(allocations.load(), 0);
}

INSTANTIATE_TEST_SUITE_P(Algorithms, RunAllocationByAlgorithm,
                         ::testing::Values(kernels::ConvAlgorithm::kAuto, kernels::ConvAlgorithm::kWinograd),
                         [](const ::testing::TestParamInfo<kernels::ConvAlgorithm>& info) {
                           return std::string(kernels::conv_algorithm_name(info.param));
                         });

TEST(RunAllocation, DetectAllocatesNothingInSteadyState) {
  const std::string config =
      testing::one_block_config_json(32, 128, 8, 8, R"("postprocess": {"score_threshold": 0.2})");
  const model_io::WeightFile weights = testing::random_weights(config);
  const std::string path = ::testing::TempDir() + "/allocation.lnw";
  model_io::write_weight_file(path, config, model_io::tensors_to_write(weights));
  detector::Detector det = detector::Detector::load(path, {2});
  const auto sweep = detector::testing::synthetic_sweep(800);
  ASSERT_TRUE(det.detect(sweep.data(), sweep.size()).ok);
  ASSERT_GT(det.detections().size(), 0u);
  allocations = 0;
  counting = true;
  for (int i = 0; i < 3; ++i) det.detect(sweep.data(), sweep.size());
  det.detect(sweep.data(), 0);
  counting = false;
  EXPECT_EQ(allocations.load(), 0);
}

}  // namespace
}  // namespace lasernet::engine
