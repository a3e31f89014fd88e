#include "lasernet/engine/network.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "../kernels/test_support.h"
#include "engine_test_support.h"
#include "lasernet/kernels/isa.h"

namespace lasernet::engine {
namespace {

using ::testing::HasSubstr;
using testing::relative_rms;
using testing::run_once;

float max_abs(const std::vector<float>& v) {
  float m = 0.0f;
  for (float x : v) m = std::max(m, std::fabs(x));
  return m;
}

struct Case {
  std::string stride, kernel;
  std::int64_t height, width;
};

class RewritesTest : public ::testing::TestWithParam<Case> {};

// The unrewritten graph runs every batch norm, ReLU, add, crop and concat as its own kernel; the
// rewritten one folds, fuses and writes in place. Same numbers up to rounding: folding changes
// the weights by one rounding (~6e-8 relative) and each layer sums in the same order, so 1e-5
// of the output's magnitude is a 100x margin over the ~1e-7 seen, while a wrong fusion is O(1).
TEST_P(RewritesTest, ChangeNothingButStepsAndMemory) {
  const Case c = GetParam();
  const std::string config = testing::small_config_json(c.stride, c.kernel);
  GraphOptions none;
  none.fold_batch_norm = none.fuse_epilogue = none.concat_in_place = false;
  Network plain = Network::from_weights(testing::random_weights(config), none);
  Network rewritten = Network::from_weights(testing::random_weights(config));
  plain.prepare(c.height, c.width, 2);
  rewritten.prepare(c.height, c.width, 2);
  const auto input = testing::random_input(static_cast<std::size_t>(5 * c.height * c.width));
  const auto expected = run_once(plain, input, 2);
  const auto got = run_once(rewritten, input, 2);
  ASSERT_EQ(got.size(), expected.size());
  const float tolerance = 1e-5f * max_abs(expected);
  for (std::size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], expected[i], tolerance) << i;

  // Rewritten: only convolutions (and a crop where the width is odd) remain, and in NHWC the
  // reorders of the NCHW input and output at the two ends.
  int reorders = 0;
  for (const std::string& step : rewritten.describe_steps()) {
    const std::string kind = step.substr(0, step.find(' '));
    EXPECT_TRUE(kind == "conv" || kind == "conv_transpose" || kind == "crop" || kind == "reorder") << step;
    reorders += kind == "reorder";
  }
  EXPECT_LE(reorders, 2);
  EXPECT_LT(rewritten.describe_steps().size(), plain.describe_steps().size() / 2);
  EXPECT_EQ(rewritten.macs(), plain.macs());
}

INSTANTIATE_TEST_SUITE_P(Shapes, RewritesTest,
                         ::testing::Values(Case{"[1, 2]", "[1, 4]", 16, 64}, Case{"[1, 2]", "[1, 4]", 16, 37},
                                           Case{"[2, 2]", "[3, 3]", 15, 41}, Case{"[1, 2]", "[3, 2]", 8, 20}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           std::string name = info.param.stride + "k" + info.param.kernel + "_" +
                                              std::to_string(info.param.height) + "x" +
                                              std::to_string(info.param.width);
                           std::string clean;
                           for (char ch : name)
                             if (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_') clean += ch;
                           return "stride" + clean;
                         });

TEST(Network, RepeatedRunsAreBitIdenticalForEveryThreadCount) {
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()));
  net.prepare(16, 64, 2);
  const auto input = testing::random_input(5 * 16 * 64);
  for (int threads : {1, 2}) {
    const auto first = run_once(net, input, threads);
    for (int repeat = 0; repeat < 3; ++repeat) EXPECT_EQ(run_once(net, input, threads), first) << threads;
  }
}

// A configuration whose network is its graph section (as an ONNX import writes it) builds the same
// engine graph as the modules that graph was lowered from: the same steps, and with the same
// weights the same output, bit for bit (one graph, one plan, one summation order). 37 columns make
// every crop of the up-sampling path cut a column.
TEST(Network, AGraphSectionRunsExactlyAsTheModulesItWasLoweredFrom) {
  const std::string modules_json = testing::small_config_json();
  const model_io::WeightFile configured = testing::random_weights(modules_json);
  nlohmann::json graph_config = nlohmann::json::parse(modules_json);
  for (const char* key : {"modules", "downsample_stride", "upsample_kernel"}) graph_config.erase(key);
  graph_config["graph"] = nlohmann::json::parse(
      model_io::graph_section_json(model_io::graph_spec(model_io::parse_model_config(modules_json, "modules"))));
  const std::vector<std::uint8_t> bytes =
      model_io::serialize_weight_file(graph_config.dump(), model_io::tensors_to_write(configured));
  Network from_modules = Network::from_weights(configured);
  Network from_graph = Network::from_weights(model_io::WeightFile::from_bytes(bytes.data(), bytes.size(), "graph"));
  ASSERT_TRUE(from_graph.config().graph.has_value());
  from_modules.prepare(16, 37, 2);
  from_graph.prepare(16, 37, 2);
  EXPECT_EQ(from_graph.describe_steps(), from_modules.describe_steps());
  const auto input = testing::random_input(5 * 16 * 37);
  EXPECT_EQ(run_once(from_graph, input, 2), run_once(from_modules, input, 2));
}

// The ISA limit at load decides each convolution's implementation, which the steps name.
std::vector<float> run_under_isa(kernels::Isa isa, const std::vector<float>& input, std::string& first_conv,
                                 LayoutChoice layout = LayoutChoice::kAuto) {
  kernels::set_isa_limit(isa);
  GraphOptions options;
  options.layout = layout;
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()), options);
  kernels::set_isa_limit(kernels::detected_isa());
  net.prepare(16, 40, 2);
  for (const std::string& step : net.describe_steps())
    if (first_conv.empty() && step.rfind("conv ", 0) == 0) first_conv = step;
  return run_once(net, input, 2);
}

TEST(Network, EveryIsaGivesTheSameResultWithinRounding) {
  const auto input = testing::random_input(5 * 16 * 40);
  std::string scalar_step;
  const auto scalar = run_under_isa(kernels::Isa::kScalar, input, scalar_step);
  EXPECT_THAT(scalar_step, HasSubstr(" nchw f32 im2col_gemm_f32_nchw"));
  // Different micro-kernels sum K in different blocks: relative 1e-5 as in the rewrite test.
  const float tolerance = 1e-5f * max_abs(scalar);
  for (kernels::Isa isa : kernels::supported_isas()) {
    std::string step;
    const auto got = run_under_isa(isa, input, step);
    if (isa != kernels::Isa::kScalar) {
      // What the list gives that ISA (its batch-reduce GEMM, on this network's layers).
      test::ScopedIsa cap(isa);
      EXPECT_THAT(
          step, HasSubstr(" nhwc f32 " + test::first_implementation(kernels::DType::kF32, kernels::active_features())));
    }
    for (std::size_t i = 0; i < got.size(); ++i)
      ASSERT_NEAR(got[i], scalar[i], tolerance) << kernels::isa_name(isa) << " " << i;
  }
  // NHWC without SIMD is the plain-loop reference implementation.
  std::string reference_step;
  const auto reference = run_under_isa(kernels::Isa::kScalar, input, reference_step, LayoutChoice::kNhwc);
  EXPECT_THAT(reference_step, HasSubstr(" nhwc f32 reference_f32_nhwc"));
  for (std::size_t i = 0; i < reference.size(); ++i) ASSERT_NEAR(reference[i], scalar[i], tolerance) << i;
}

// Every node kind in NHWC (batch norm, ReLU, add, crop and concat copies unfused; slices in place
// or copied) against the NCHW graph: the same sums in other orders, so relative 1e-5 as above.
TEST(Network, NhwcAndNchwAgreeWithAndWithoutRewrites) {
  const std::string config = testing::small_config_json("[1, 2]", "[1, 4]");
  const auto input = testing::random_input(5 * 16 * 37);
  for (bool rewrite : {false, true}) {
    std::vector<float> outputs[2];
    for (LayoutChoice layout : {LayoutChoice::kNchw, LayoutChoice::kNhwc}) {
      GraphOptions options;
      options.fold_batch_norm = options.fuse_epilogue = options.concat_in_place = rewrite;
      options.layout = layout;
      Network net = Network::from_weights(testing::random_weights(config), options);
      net.prepare(16, 37, 2);
      for (const std::string& step : net.describe_steps()) {
        if (step.rfind("reorder", 0) == 0) continue;
        EXPECT_THAT(step, HasSubstr(layout == LayoutChoice::kNhwc ? " nhwc" : " nchw")) << step;
      }
      outputs[layout == LayoutChoice::kNhwc] = run_once(net, input, 2);
    }
    const float tolerance = 1e-5f * max_abs(outputs[0]);
    for (std::size_t i = 0; i < outputs[0].size(); ++i)
      ASSERT_NEAR(outputs[1][i], outputs[0][i], tolerance) << "rewrites " << rewrite << " at " << i;
  }
}

using test::bf16_runs;

// bf16 with and without the rewrites against fp32. Unrewritten, batch norm, ReLU and add run in
// fp32 between conversions, so both exercise every conversion the plan can insert. bf16 keeps 8
// significant bits (2^-9 relative per rounding) and a value passes ~20 roundings from input to
// head here: 3e-2 relative RMS is ten times the 2.3e-3 to 2.7e-3 measured, while a wrong conversion,
// slice or element type is O(1). (Layer by layer the bf16 kernels are held to their reference
// twin exactly up to summation order; the PyTorch parity test holds the network to an emulation.)
TEST(Network, Bf16AgreesWithFp32WithinItsRoundingWithAndWithoutRewrites) {
  if (!bf16_runs()) GTEST_SKIP() << "this CPU lacks bf16 dot products (or they are withheld)";
  const std::string config = testing::small_config_json("[1, 2]", "[1, 4]");
  const auto input = testing::random_input(5 * 16 * 37);
  Network fp32 = Network::from_weights(testing::random_weights(config));
  fp32.prepare(16, 37, 2);
  const auto expected = run_once(fp32, input, 2);
  for (bool rewrite : {false, true}) {
    GraphOptions options;
    options.fold_batch_norm = options.fuse_epilogue = options.concat_in_place = rewrite;
    options.precision = Precision::kBf16;
    Network net = Network::from_weights(testing::random_weights(config), options);
    net.prepare(16, 37, 2);
    const auto got = run_once(net, input, 2);
    for (float v : got) ASSERT_TRUE(std::isfinite(v));
    EXPECT_LT(relative_rms(got, expected), 3e-2) << "rewrites " << rewrite;
    EXPECT_EQ(run_once(net, input, 1), got) << "1 and 2 threads differ, rewrites " << rewrite;
    int reorders = 0;
    const std::vector<std::string> steps = net.describe_steps();
    for (const std::string& step : steps) {
      reorders += step.rfind("reorder", 0) == 0;
      if (step.rfind("conv", 0) != 0 || step.find("head") != std::string::npos) continue;
      // The first block's two convolutions read the raw input and stay fp32; every other one is bf16.
      if (step.find("extract_1a.blocks.0.conv1") != std::string::npos ||
          step.find("extract_1a.blocks.0.skip_conv") != std::string::npos) {
        EXPECT_THAT(step, HasSubstr(" nhwc f32 ")) << step;
      } else {
        EXPECT_THAT(step, HasSubstr(std::string(" nhwc bf16 ") + test::bf16_implementation())) << step;
      }
    }
    if (rewrite) {
      // Only the fp32 NCHW input's conversion to NHWC, the first block's two fp32 outputs to bf16,
      // and the head's fp32 NHWC -> NCHW output.
      EXPECT_EQ(reorders, 4);
      bool head_writes_f32 = false;
      for (const std::string& step : steps)
        head_writes_f32 =
            head_writes_f32 || (step.rfind("conv head", 0) == 0 && step.find(" nhwc f32 ") != std::string::npos);
      EXPECT_TRUE(head_writes_f32);
    }
  }
}

TEST(Network, Bf16HalvesTheActivationArena) {
  if (!bf16_runs()) GTEST_SKIP() << "this CPU lacks bf16 dot products (or they are withheld)";
  const std::string config = testing::small_config_json();
  GraphOptions options;
  options.precision = Precision::kBf16;
  Network fp32 = Network::from_weights(testing::random_weights(config));
  Network bf16 = Network::from_weights(testing::random_weights(config), options);
  fp32.prepare(64, 512, 1);
  bf16.prepare(64, 512, 1);
  // Every intermediate but the head's fp32 output is half the size and the liveness is the same,
  // so at most half the fp32 arena plus the head's output (its NHWC copy before the reorder).
  const std::size_t head_bytes = static_cast<std::size_t>(fp32.output_channels() * 64 * 512) * sizeof(float);
  EXPECT_LE(bf16.memory().arena_bytes, fp32.memory().arena_bytes / 2 + head_bytes);
  EXPECT_LT(bf16.memory().arena_bytes, fp32.memory().arena_bytes);
  EXPECT_LT(bf16.memory().weight_bytes, fp32.memory().weight_bytes);
}

TEST(Network, Bf16IsRefusedByNameWhereItCannotRun) {
  const std::string config = testing::small_config_json();
  GraphOptions options;
  options.precision = Precision::kBf16;
  {
    test::ScopedFeatureMask mask(kernels::kBf16DotFeature);
    try {
      Network::from_weights(testing::random_weights(config), options);
      ADD_FAILURE() << "bf16 loaded with its dot product withheld";
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr("precision bf16"));
      EXPECT_THAT(e.what(), HasSubstr(test::needs(test::bf16_implementation(), kernels::kBf16DotFeature)));
    }
  }
  options.layout = LayoutChoice::kNchw;
  EXPECT_THROW(Network::from_weights(testing::random_weights(config), options), std::invalid_argument);
  EXPECT_EQ(parse_precision("bf16"), Precision::kBf16);
  EXPECT_STREQ(precision_name(Precision::kFp32), "fp32");
  try {
    parse_precision("int4");
    ADD_FAILURE() << "int4 parsed";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown precision 'int4': expected fp32, bf16 or int8"));
  }
}

TEST(Network, ArenaIsFarBelowTheSumOfIntermediates) {
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()));
  net.prepare(64, 512, 1);
  const MemoryReport m = net.memory();
  // ~40 intermediates of which at most ~4 are alive together.
  EXPECT_LT(m.arena_bytes * 4, m.sum_intermediate_bytes);
  // At least the largest pair that must coexist: a block's input and its conv1 output (8x64x512 each).
  EXPECT_GE(m.arena_bytes, 2u * 8 * 64 * 512 * sizeof(float));
}

TEST(Network, CanBePreparedAgainForAnotherSize) {
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()));
  net.prepare(16, 64, 1);
  const auto a = run_once(net, testing::random_input(5 * 16 * 64), 1);
  net.prepare(16, 33, 2);
  EXPECT_EQ(net.width(), 33);
  const auto b = run_once(net, testing::random_input(5 * 16 * 33), 2);
  EXPECT_EQ(b.size(), static_cast<std::size_t>(44 * 16 * 33));
  for (float v : b) ASSERT_TRUE(std::isfinite(v));
}

template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}

TEST(Network, MisuseIsReportedNotCrashed) {
  Network net = Network::from_weights(testing::random_weights(testing::small_config_json()));
  std::vector<float> buffer(44 * 16 * 64);
  EXPECT_THAT(error_of([&] { net.run(buffer.data(), buffer.data(), 1); }), HasSubstr("call prepare() first"));
  EXPECT_THAT(error_of([&] { net.prepare(0, 64, 1); }), HasSubstr("input size 0x64 is empty"));
  EXPECT_THAT(error_of([&] { net.prepare(16, 64, 0); }), HasSubstr("max_threads must be 1 to 256, got 0"));
  // Up-front limits: named with what was asked, before anything is allocated (these used to end in
  // std::bad_alloc after seconds and gigabytes).
  EXPECT_THAT(error_of([&] { net.prepare(16, 64, 1000000); }), HasSubstr("max_threads must be 1 to 256, got 1000000"));
  EXPECT_THAT(error_of([&] { net.prepare(64, 1000000, 1); }),
              HasSubstr("input size 64x1000000 exceeds the largest range image taken, 1024x16384"));
  GraphOptions capped;
  capped.max_memory_bytes = 1 << 20;
  Network small = Network::from_weights(testing::random_weights(testing::small_config_json()), capped);
  EXPECT_THAT(error_of([&] { small.prepare(64, 4096, 1); }),
              HasSubstr("GiB of activations and workspace, more than the configured limit "
                        "(GraphOptions::max_memory_bytes), 0.001 GiB"));
  small.prepare(2, 8, 1);  // a size under the cap still plans
  // A refused prepare leaves the network unprepared, not the new size's steps over the old arena.
  EXPECT_THAT(error_of([&] { small.prepare(64, 4096, 1); }), HasSubstr("more than the configured limit"));
  EXPECT_THAT(error_of([&] { small.run(buffer.data(), buffer.data(), 1); }), HasSubstr("call prepare() first"));
  net.prepare(16, 64, 1);
  EXPECT_THAT(error_of([&] { net.run(buffer.data(), buffer.data(), 2); }), HasSubstr("2 threads requested"));
  EXPECT_THAT(error_of([&] { net.run(nullptr, buffer.data(), 1); }), HasSubstr("must not be null"));
  EXPECT_THAT(error_of([] { Network::load("/nonexistent/model.lnw"); }),
              HasSubstr("/nonexistent/model.lnw: cannot open"));
}

}  // namespace
}  // namespace lasernet::engine
