#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::kernels {

// CPU features the kernels can use, one bit each. A kernel states the set it needs; the CPU, the
// ISA limit and the feature mask decide which of them may run (active_features()). One bit space
// for both architectures, so a kernel's requirement reads the same everywhere; a build detects and
// names only its own architecture's features.
using CpuFeatures = std::uint32_t;
enum CpuFeature : CpuFeatures {
  // x86-64
  kFeatureAvx2 = 1u << 0,
  kFeatureFma = 1u << 1,
  kFeatureAvx512f = 1u << 2,
  kFeatureAvx512dq = 1u << 3,
  kFeatureAvx512bw = 1u << 4,
  kFeatureAvx512vl = 1u << 5,
  kFeatureAvx512Bf16 = 1u << 6,
  kFeatureAvx512Vnni = 1u << 7,
  // AArch64, named as Linux's /proc/cpuinfo names them
  kFeatureAsimd = 1u << 8,     // Advanced SIMD (NEON), fp32 FMA included: every AArch64 CPU
  kFeatureBf16 = 1u << 9,      // FEAT_BF16: BFDOT, BFMMLA (Neoverse N2 and V1; not Cortex-A78)
  kFeatureDotProd = 1u << 10,  // FEAT_DotProd: SDOT, UDOT (Cortex-A76 and later)
  kFeatureI8mm = 1u << 11,     // FEAT_I8MM: SMMLA, USMMLA, USDOT, SUDOT
};
inline constexpr CpuFeatures kAvx2Features = kFeatureAvx2 | kFeatureFma;
inline constexpr CpuFeatures kAvx512Features =
    kAvx2Features | kFeatureAvx512f | kFeatureAvx512dq | kFeatureAvx512bw | kFeatureAvx512vl;
inline constexpr CpuFeatures kNeonFeatures = kFeatureAsimd;

#if defined(__aarch64__)
inline constexpr CpuFeatures kAllFeatures = kNeonFeatures | kFeatureBf16 | kFeatureDotProd | kFeatureI8mm;
// What the bf16 and the int8 convolutions need beyond the fp32 level on this architecture: tests
// withhold them to reach the refusals, and messages name them.
inline constexpr CpuFeature kBf16DotFeature = kFeatureBf16;
inline constexpr CpuFeature kInt8DotFeature = kFeatureDotProd;
#elif defined(__x86_64__)
inline constexpr CpuFeatures kAllFeatures = kAvx512Features | kFeatureAvx512Bf16 | kFeatureAvx512Vnni;
inline constexpr CpuFeature kBf16DotFeature = kFeatureAvx512Bf16;
inline constexpr CpuFeature kInt8DotFeature = kFeatureAvx512Vnni;
#else
#error "lasernet-cpu builds for x86-64 and AArch64"
#endif

// This build's features: "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl",
// "avx512_bf16", "avx512_vnni" on x86-64; "asimd", "bf16", "dotprod", "i8mm" on AArch64.
const char* feature_name(CpuFeature feature);
// The names of the set bits, space-separated, or "none".
std::string describe_features(CpuFeatures features);
// Comma-separated feature names of this build's architecture; throws std::invalid_argument naming
// an unknown one.
CpuFeatures parse_features(const std::string& names);

// What this CPU has: CPUID on x86-64, the kernel's HWCAP bits (getauxval) on AArch64.
CpuFeatures detected_features();

// Instruction-set levels the kernels are compiled for, each a cap on the features. x86-64:
// scalar (none), avx2 (AVX2 and FMA), avx512 (everything); AArch64: scalar (none), neon
// (everything). A build knows only its own architecture's levels.
enum class Isa { kScalar = 0, kAvx2 = 1, kAvx512 = 2, kNeon = 3 };

// This build's levels, least capable first.
const std::vector<Isa>& isa_levels();

const char* isa_name(Isa isa);

// Parses one of this build's level names; throws std::invalid_argument naming the text and the
// names it takes otherwise.
Isa parse_isa(const std::string& text);

// The highest level whose features this CPU has.
Isa detected_isa();

// Every level the CPU can run, least capable first; tests loop over these.
std::vector<Isa> supported_isas();

// The features the kernels may use: the detected ones, within the ISA limit (LASERNET_ISA, read
// once, and set_isa_limit()), less the masked ones (LASERNET_ISA_MASK, a comma-separated list read
// once, and set_feature_mask()). Never more than the CPU has.
CpuFeatures active_features();

// The highest level whose features are all active.
Isa active_isa();

// Caps the kernels at `limit` (or lower, if the CPU lacks it). Not thread-safe against running
// kernels: call it before inference starts (the engine chooses its kernels when it loads).
// Throws std::invalid_argument for a level of another architecture.
void set_isa_limit(Isa limit);

// Withholds single features from the kernels (for example kBf16DotFeature), on top of the ISA
// limit, so every dispatch branch can be reached on one machine; 0 withholds none. Same threading
// rule as set_isa_limit().
void set_feature_mask(CpuFeatures withheld);
CpuFeatures feature_mask();

}  // namespace lasernet::kernels
