#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::kernels {

// CPU features the kernels can use, one bit each. A kernel states the set it needs; the CPU, the
// ISA limit and the feature mask decide which of them may run (active_features()).
using CpuFeatures = std::uint32_t;
enum CpuFeature : CpuFeatures {
  kFeatureAvx2 = 1u << 0,
  kFeatureFma = 1u << 1,
  kFeatureAvx512f = 1u << 2,
  kFeatureAvx512dq = 1u << 3,
  kFeatureAvx512bw = 1u << 4,
  kFeatureAvx512vl = 1u << 5,
  kFeatureAvx512Bf16 = 1u << 6,
  kFeatureAvx512Vnni = 1u << 7,
};
inline constexpr CpuFeatures kAvx2Features = kFeatureAvx2 | kFeatureFma;
inline constexpr CpuFeatures kAvx512Features =
    kAvx2Features | kFeatureAvx512f | kFeatureAvx512dq | kFeatureAvx512bw | kFeatureAvx512vl;
inline constexpr CpuFeatures kAllFeatures = kAvx512Features | kFeatureAvx512Bf16 | kFeatureAvx512Vnni;

// "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl", "avx512_bf16", "avx512_vnni".
const char* feature_name(CpuFeature feature);
// The names of the set bits, space-separated, or "none".
std::string describe_features(CpuFeatures features);
// Comma-separated feature names; throws std::invalid_argument naming an unknown one.
CpuFeatures parse_features(const std::string& names);

// What this CPU has, from CPUID.
CpuFeatures detected_features();

// Instruction-set levels the kernels are compiled for, ordered from least to most capable: a cap
// on the features (scalar: none, avx2: AVX2 and FMA, avx512: everything).
enum class Isa { kScalar = 0, kAvx2 = 1, kAvx512 = 2 };

const char* isa_name(Isa isa);

// Parses "scalar", "avx2" or "avx512"; throws std::invalid_argument naming the text otherwise.
Isa parse_isa(const std::string& text);

// The highest level whose features (kAvx2Features, kAvx512Features) this CPU has.
Isa detected_isa();

// Every ISA the CPU can run, least capable first; tests loop over these.
std::vector<Isa> supported_isas();

// The features the kernels may use: the detected ones, within the ISA limit (LASERNET_ISA, read
// once, and set_isa_limit()), less the masked ones (LASERNET_ISA_MASK, a comma-separated list read
// once, and set_feature_mask()). Never more than the CPU has.
CpuFeatures active_features();

// The highest level whose features are all active.
Isa active_isa();

// Caps the kernels at `limit` (or lower, if the CPU lacks it). Not thread-safe against running
// kernels: call it before inference starts (the engine chooses its kernels when it loads).
void set_isa_limit(Isa limit);

// Withholds single features from the kernels (for example kFeatureAvx512Bf16), on top of the
// ISA limit, so every dispatch branch can be reached on one machine; 0 withholds none. Same
// threading rule as set_isa_limit().
void set_feature_mask(CpuFeatures withheld);
CpuFeatures feature_mask();

}  // namespace lasernet::kernels
