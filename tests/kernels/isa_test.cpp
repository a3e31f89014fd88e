#include "lasernet/kernels/isa.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "test_support.h"

namespace lasernet {
namespace {

using kernels::Isa;

TEST(Isa, ParsesNamesAndRejectsUnknownOnes) {
  EXPECT_EQ(kernels::parse_isa("scalar"), Isa::kScalar);
  EXPECT_EQ(kernels::parse_isa("avx2"), Isa::kAvx2);
  EXPECT_EQ(kernels::parse_isa("avx512"), Isa::kAvx512);
  try {
    kernels::parse_isa("sse9");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sse9"), std::string::npos);
  }
}

TEST(Isa, LimitLowersButNeverRaisesBeyondTheCpu) {
  const Isa detected = kernels::detected_isa();
  {
    test::ScopedIsa limit(Isa::kScalar);
    EXPECT_EQ(kernels::active_isa(), Isa::kScalar);
  }
  {
    test::ScopedIsa limit(Isa::kAvx512);
    EXPECT_EQ(kernels::active_isa(), detected);
  }
  EXPECT_EQ(kernels::supported_isas().back(), detected);
  EXPECT_EQ(kernels::supported_isas().front(), Isa::kScalar);
}

TEST(Isa, FeatureNamesRoundTripAndUnknownOnesAreNamed) {
  EXPECT_EQ(kernels::parse_features("avx512_bf16,avx512_vnni"),
            kernels::kFeatureAvx512Bf16 | kernels::kFeatureAvx512Vnni);
  EXPECT_EQ(kernels::parse_features(kernels::feature_name(kernels::kFeatureFma)), kernels::kFeatureFma);
  EXPECT_EQ(kernels::describe_features(kernels::kAvx2Features), "avx2 fma");
  EXPECT_EQ(kernels::describe_features(0), "none");
  try {
    kernels::parse_features("avx2,bf16");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'bf16'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("avx512_bf16"), std::string::npos) << e.what();
  }
}

TEST(Isa, ActiveFeaturesAreTheCpusWithinTheLimitLessTheMask) {
  const kernels::CpuFeatures detected = kernels::detected_features();
  EXPECT_EQ(kernels::active_features() & ~detected, 0u);
  {
    test::ScopedIsa limit(Isa::kAvx2);
    EXPECT_EQ(kernels::active_features(), detected & kernels::kAvx2Features);
  }
  {
    // The dot-product extensions are not part of a level: withholding them keeps the level.
    test::ScopedFeatureMask mask(kernels::kFeatureAvx512Bf16 | kernels::kFeatureAvx512Vnni);
    EXPECT_EQ(kernels::active_features() & (kernels::kFeatureAvx512Bf16 | kernels::kFeatureAvx512Vnni), 0u);
    EXPECT_EQ(kernels::active_isa(), kernels::detected_isa());
  }
  if (kernels::detected_isa() == Isa::kAvx512) {
    test::ScopedFeatureMask mask(kernels::kFeatureAvx512bw);
    EXPECT_EQ(kernels::active_isa(), Isa::kAvx2);
  }
  {
    test::ScopedFeatureMask mask(kernels::kFeatureFma);
    EXPECT_EQ(kernels::active_isa(), Isa::kScalar);
  }
  EXPECT_EQ(kernels::active_isa(), kernels::detected_isa());
}

}  // namespace
}  // namespace lasernet
