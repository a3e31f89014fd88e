#include "lasernet/kernels/gemm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/reference.h"
#include "test_support.h"

namespace lasernet {
namespace {

using kernels::AlignedBuffer;
using kernels::GemmArgs;

struct GemmCase {
  std::int64_t m, n, k;
  bool trans_a, trans_b, bias, residual, relu;
  std::int64_t pad;  // extra leading-dimension elements, so ld != width is exercised
};

struct GemmData {
  std::vector<float> a, b, bias, residual;
  GemmArgs args;
  std::vector<float> abs_sum;  // per element of C: sum_k |a||b| + |bias| + |residual|
};

GemmData make_data(const GemmCase& c, std::mt19937& rng) {
  GemmData d;
  GemmArgs& g = d.args;
  g.m = c.m, g.n = c.n, g.k = c.k;
  g.trans_a = c.trans_a, g.trans_b = c.trans_b;
  g.lda = (c.trans_a ? c.m : c.k) + c.pad;
  g.ldb = (c.trans_b ? c.k : c.n) + c.pad;
  g.ldc = c.n + c.pad;
  d.a = test::random_floats(static_cast<std::size_t>((c.trans_a ? c.k : c.m) * g.lda), rng);
  d.b = test::random_floats(static_cast<std::size_t>((c.trans_b ? c.n : c.k) * g.ldb), rng);
  if (c.bias) d.bias = test::random_floats(c.m, rng);
  if (c.residual) d.residual = test::random_floats(c.m * (c.n + 3), rng);
  g.a = d.a.data(), g.b = d.b.data();
  g.epilogue.bias = c.bias ? d.bias.data() : nullptr;
  g.epilogue.residual = c.residual ? d.residual.data() : nullptr;
  g.epilogue.ldr = c.n + 3;
  g.epilogue.relu = c.relu;
  d.abs_sum.assign(c.m * c.n, 0.0);
  for (std::int64_t i = 0; i < c.m; ++i) {
    for (std::int64_t j = 0; j < c.n; ++j) {
      double s = 0.0;
      for (std::int64_t p = 0; p < c.k; ++p) {
        const float a = c.trans_a ? d.a[p * g.lda + i] : d.a[i * g.lda + p];
        const float b = c.trans_b ? d.b[j * g.ldb + p] : d.b[p * g.ldb + j];
        s += std::fabs(static_cast<double>(a) * b);
      }
      if (c.bias) s += std::fabs(d.bias[i]);
      if (c.residual) s += std::fabs(d.residual[i * (c.n + 3) + j]);
      d.abs_sum[i * c.n + j] = static_cast<float>(s);
    }
  }
  return d;
}

std::vector<float> run_optimized(GemmArgs g, int threads) {
  std::vector<float> c(static_cast<std::size_t>(g.m * g.ldc), -7.0f);
  g.c = c.data();
  AlignedBuffer ws(kernels::sgemm_workspace_floats(g.m, g.n, g.k, threads));
  kernels::sgemm(g, ws.data(), ws.size(), threads);
  return c;
}

std::vector<GemmCase> random_cases(std::mt19937& rng, int count) {
  // Sizes around the register tiles (6, 8, 16, 48) and cache blocks (96, 128, 288, 576, 768) of
  // every ISA.
  const std::int64_t sizes[] = {1, 2, 5, 6, 7, 8, 9, 15, 16, 17, 31, 47, 48, 49, 95, 97, 129, 130, 289, 577, 800};
  std::uniform_int_distribution<int> pick(0, sizeof(sizes) / sizeof(sizes[0]) - 1), coin(0, 1), pad(0, 5);
  std::vector<GemmCase> cases;
  for (int i = 0; i < count; ++i) {
    GemmCase c{sizes[pick(rng)], sizes[pick(rng)], sizes[pick(rng)], coin(rng) == 1, coin(rng) == 1,
               coin(rng) == 1,   coin(rng) == 1,   coin(rng) == 1,   pad(rng)};
    if (c.m * c.n * c.k > 4'000'000) c.k = 9;  // keeps the double-precision reference quick
    cases.push_back(c);
  }
  return cases;
}

class GemmIsaTest : public ::testing::TestWithParam<kernels::Isa> {};

void expect_matches_reference(kernels::Isa isa, const GemmCase& c, const GemmData& d) {
  std::vector<float> expected(static_cast<std::size_t>(c.m * d.args.ldc), -7.0f);
  GemmArgs ref = d.args;
  ref.c = expected.data();
  kernels::reference::sgemm(ref);
  for (int threads : {1, 2}) {
    const std::vector<float> got = run_optimized(d.args, threads);
    SCOPED_TRACE(test::isa_label(isa, threads) + " m=" + std::to_string(c.m) + " n=" + std::to_string(c.n) +
                 " k=" + std::to_string(c.k));
    for (std::int64_t i = 0; i < c.m; ++i) {
      for (std::int64_t j = 0; j < c.n; ++j) {
        const double bound = test::dot_error_bound(c.k, d.abs_sum[i * c.n + j], 2);
        ASSERT_NEAR(got[i * d.args.ldc + j], expected[i * d.args.ldc + j], bound) << "at " << i << "," << j;
      }
      for (std::int64_t j = c.n; j < d.args.ldc; ++j) {
        ASSERT_EQ(got[i * d.args.ldc + j], -7.0f) << "wrote into the padding at " << i << "," << j;
      }
    }
  }
}

TEST_P(GemmIsaTest, MatchesReferenceWithinDotProductErrorBound) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(1234);
  for (const GemmCase& c : random_cases(rng, 60)) expect_matches_reference(GetParam(), c, make_data(c, rng));
}

// With all of A in one row block, the micro-kernel calls move each next block of B into the
// packed layout themselves, and blocks with a partial panel fall back to the packer. These shapes
// cross several deep k blocks and narrow column blocks (kc up to 576, nc 96), end in a partial
// panel, read B with ldb != n, and sit on both sides of the one-row-block limit (mc 128 or 132).
TEST_P(GemmIsaTest, BlocksCopiedByTheCallsMatchTheReference) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(77);
  for (const GemmCase& c : {GemmCase{64, 356, 1200, false, false, true, true, true, 3},
                            GemmCase{128, 200, 700, true, false, false, false, true, 0},
                            GemmCase{133, 200, 700, false, false, true, false, false, 5},
                            GemmCase{7, 1000, 577, false, false, false, true, false, 1}}) {
    expect_matches_reference(GetParam(), c, make_data(c, rng));
  }
}

TEST_P(GemmIsaTest, ThreadCountDoesNotChangeBits) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(99);
  const GemmCase c{64, 3000, 576, false, false, true, true, true, 0};
  GemmData d = make_data(c, rng);
  EXPECT_EQ(run_optimized(d.args, 1), run_optimized(d.args, 2));
  EXPECT_EQ(run_optimized(d.args, 2), run_optimized(d.args, 2));
}

TEST_P(GemmIsaTest, EmptyAndZeroKDimensions) {
  test::ScopedIsa isa(GetParam());
  std::mt19937 rng(5);
  // k = 0: C is the epilogue of zero, i.e. relu(bias + residual).
  GemmData d = make_data({5, 7, 0, false, false, true, true, true, 1}, rng);
  const std::vector<float> got = run_optimized(d.args, 2);
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 7; ++j) {
      const float expected = std::max(0.0f, d.bias[i] + d.residual[i * 10 + j]);
      EXPECT_FLOAT_EQ(got[i * d.args.ldc + j], expected);
    }
  }
  // m = 0 or n = 0: nothing to do and nothing written.
  for (const GemmCase& c : {GemmCase{0, 5, 3, false, false, false, false, false, 0},
                            GemmCase{4, 0, 3, false, false, false, false, false, 0}}) {
    GemmData e = make_data(c, rng);
    EXPECT_NO_THROW(run_optimized(e.args, 2));
  }
}

INSTANTIATE_TEST_SUITE_P(AllSupportedIsas, GemmIsaTest, ::testing::ValuesIn(kernels::supported_isas()),
                         [](const auto& info) { return std::string(kernels::isa_name(info.param)); });

TEST(Gemm, RejectsInconsistentArguments) {
  std::vector<float> a(12), b(12), c(16);
  GemmArgs g;
  g.m = 4, g.n = 4, g.k = 3;
  g.a = a.data(), g.lda = 3, g.b = b.data(), g.ldb = 4, g.c = c.data(), g.ldc = 4;
  AlignedBuffer ws(kernels::sgemm_workspace_floats(4, 4, 3, 1));
  GemmArgs bad = g;
  bad.lda = 2;
  EXPECT_THROW(kernels::sgemm(bad, ws.data(), ws.size(), 1), std::invalid_argument);
  bad = g;
  bad.m = -1;
  EXPECT_THROW(kernels::sgemm(bad, ws.data(), ws.size(), 1), std::invalid_argument);
  bad = g;
  bad.b = nullptr;
  EXPECT_THROW(kernels::sgemm(bad, ws.data(), ws.size(), 1), std::invalid_argument);
  EXPECT_THROW(kernels::sgemm(g, ws.data(), ws.size() - 1, 1), std::invalid_argument);
  EXPECT_THROW(kernels::sgemm(g, ws.data(), ws.size(), 0), std::invalid_argument);
  try {
    bad = g;
    bad.ldc = 3;
    kernels::sgemm(bad, ws.data(), ws.size(), 1);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ldc"), std::string::npos) << e.what();
  }
}

TEST(Gemm, ReluKeepsNaN) {
  // PyTorch's relu propagates NaN; the fused epilogue must not turn a NaN input into 0.
  std::vector<float> a = {std::nanf(""), 1.0f}, b = {1.0f, 1.0f};
  GemmArgs g;
  g.m = 1, g.n = 1, g.k = 2;
  g.a = a.data(), g.lda = 2, g.b = b.data(), g.ldb = 1, g.ldc = 1;
  g.epilogue.relu = true;
  EXPECT_TRUE(std::isnan(run_optimized(g, 1)[0]));
}

}  // namespace
}  // namespace lasernet
