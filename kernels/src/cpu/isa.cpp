#include "lasernet/kernels/isa.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <stdexcept>

#if defined(__aarch64__)
#include <asm/hwcap.h>
#include <sys/auxv.h>
#endif

namespace lasernet::kernels {
namespace {

#if defined(__aarch64__)
constexpr CpuFeature kFeatures[] = {kFeatureAsimd, kFeatureBf16, kFeatureDotProd, kFeatureI8mm};
const std::vector<Isa> kLevels = {Isa::kScalar, Isa::kNeon};
#else
constexpr CpuFeature kFeatures[] = {kFeatureAvx2,     kFeatureFma,      kFeatureAvx512f,    kFeatureAvx512dq,
                                    kFeatureAvx512bw, kFeatureAvx512vl, kFeatureAvx512Bf16, kFeatureAvx512Vnni};
const std::vector<Isa> kLevels = {Isa::kScalar, Isa::kAvx2, Isa::kAvx512};
#endif

bool in_this_build(Isa isa) { return std::find(kLevels.begin(), kLevels.end(), isa) != kLevels.end(); }

// What a level needs of the CPU to run.
CpuFeatures required_features(Isa isa) {
  switch (isa) {
    case Isa::kScalar:
      return 0;
    case Isa::kAvx2:
      return kAvx2Features;
    case Isa::kAvx512:
      return kAvx512Features;
    case Isa::kNeon:
      return kNeonFeatures;
  }
  return 0;
}

// What a level lets the kernels use: the top level adds the dot-product extensions, which are
// features withheld one by one rather than levels of their own.
CpuFeatures cap_features(Isa isa) { return isa == kLevels.back() ? kAllFeatures : required_features(isa); }

Isa highest_isa(CpuFeatures features) {
  for (auto level = kLevels.rbegin(); level != kLevels.rend(); ++level)
    if ((features & required_features(*level)) == required_features(*level)) return *level;
  return Isa::kScalar;
}

std::string level_names() {
  std::string names;
  for (std::size_t i = 0; i < kLevels.size(); ++i)
    names += std::string(i == 0 ? "" : i + 1 == kLevels.size() ? " or " : ", ") + isa_name(kLevels[i]);
  return names;
}

const char* environment(const char* name) {
  const char* text = std::getenv(name);
  return text != nullptr && *text != '\0' ? text : nullptr;
}

std::atomic<int>& isa_limit() {
  static std::atomic<int> limit{static_cast<int>(
      environment("LASERNET_ISA") != nullptr ? parse_isa(environment("LASERNET_ISA")) : kLevels.back())};
  return limit;
}

std::atomic<CpuFeatures>& mask() {
  static std::atomic<CpuFeatures> withheld{
      environment("LASERNET_ISA_MASK") != nullptr ? parse_features(environment("LASERNET_ISA_MASK")) : 0};
  return withheld;
}

}  // namespace

const char* feature_name(CpuFeature feature) {
  switch (feature) {
    case kFeatureAvx2:
      return "avx2";
    case kFeatureFma:
      return "fma";
    case kFeatureAvx512f:
      return "avx512f";
    case kFeatureAvx512dq:
      return "avx512dq";
    case kFeatureAvx512bw:
      return "avx512bw";
    case kFeatureAvx512vl:
      return "avx512vl";
    case kFeatureAvx512Bf16:
      return "avx512_bf16";
    case kFeatureAvx512Vnni:
      return "avx512_vnni";
    case kFeatureAsimd:
      return "asimd";
    case kFeatureBf16:
      return "bf16";
    case kFeatureDotProd:
      return "dotprod";
    case kFeatureI8mm:
      return "i8mm";
  }
  return "unknown";
}

std::string describe_features(CpuFeatures features) {
  std::string names;
  for (CpuFeature f : kFeatures)
    if ((features & f) != 0) names += (names.empty() ? "" : " ") + std::string(feature_name(f));
  return names.empty() ? "none" : names;
}

CpuFeatures parse_features(const std::string& names) {
  CpuFeatures features = 0;
  std::size_t start = 0;
  while (start <= names.size()) {
    const std::size_t comma = names.find(',', start);
    const std::string name = names.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    bool known = false;
    for (CpuFeature f : kFeatures) {
      if (name == feature_name(f)) {
        features |= f;
        known = true;
      }
    }
    if (!known) {
      std::string all;
      for (CpuFeature f : kFeatures) all += (all.empty() ? "" : ", ") + std::string(feature_name(f));
      throw std::invalid_argument("unknown CPU feature '" + name + "': expected one of " + all);
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return features;
}

CpuFeatures detected_features() {
  static const CpuFeatures detected = [] {
    CpuFeatures f = 0;
#if defined(__aarch64__)
    const unsigned long hwcap = getauxval(AT_HWCAP), hwcap2 = getauxval(AT_HWCAP2);
    if ((hwcap & HWCAP_ASIMD) != 0) f |= kFeatureAsimd;
    if ((hwcap & HWCAP_ASIMDDP) != 0) f |= kFeatureDotProd;
    if ((hwcap2 & HWCAP2_BF16) != 0) f |= kFeatureBf16;
    if ((hwcap2 & HWCAP2_I8MM) != 0) f |= kFeatureI8mm;
#else
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2")) f |= kFeatureAvx2;
    if (__builtin_cpu_supports("fma")) f |= kFeatureFma;
    if (__builtin_cpu_supports("avx512f")) f |= kFeatureAvx512f;
    if (__builtin_cpu_supports("avx512dq")) f |= kFeatureAvx512dq;
    if (__builtin_cpu_supports("avx512bw")) f |= kFeatureAvx512bw;
    if (__builtin_cpu_supports("avx512vl")) f |= kFeatureAvx512vl;
    if (__builtin_cpu_supports("avx512bf16")) f |= kFeatureAvx512Bf16;
    if (__builtin_cpu_supports("avx512vnni")) f |= kFeatureAvx512Vnni;
#endif
    return f;
  }();
  return detected;
}

const std::vector<Isa>& isa_levels() { return kLevels; }

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::kScalar:
      return "scalar";
    case Isa::kAvx2:
      return "avx2";
    case Isa::kAvx512:
      return "avx512";
    case Isa::kNeon:
      return "neon";
  }
  return "unknown";
}

Isa parse_isa(const std::string& text) {
  for (Isa level : kLevels)
    if (text == isa_name(level)) return level;
  throw std::invalid_argument("unknown ISA '" + text + "': expected " + level_names());
}

Isa detected_isa() { return highest_isa(detected_features()); }

std::vector<Isa> supported_isas() {
  std::vector<Isa> isas;
  const CpuFeatures detected = detected_features();
  for (Isa level : kLevels)
    if ((detected & required_features(level)) == required_features(level)) isas.push_back(level);
  return isas;
}

CpuFeatures active_features() {
  const Isa limit = static_cast<Isa>(isa_limit().load(std::memory_order_relaxed));
  return detected_features() & cap_features(limit) & ~mask().load(std::memory_order_relaxed);
}

Isa active_isa() { return highest_isa(active_features()); }

void set_isa_limit(Isa limit) {
  if (!in_this_build(limit))
    throw std::invalid_argument(std::string("ISA ") + isa_name(limit) +
                                " is not one of this build's: " + level_names());
  isa_limit().store(static_cast<int>(limit), std::memory_order_relaxed);
}

void set_feature_mask(CpuFeatures withheld) { mask().store(withheld, std::memory_order_relaxed); }

CpuFeatures feature_mask() { return mask().load(std::memory_order_relaxed); }

}  // namespace lasernet::kernels
