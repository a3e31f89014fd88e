#include <gtest/gtest.h>

#include <stdexcept>

#include "lasernet/kernels/isa.h"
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

}  // namespace
}  // namespace lasernet
