#include "lasernet/kernels/isa.h"

#include <atomic>
#include <cstdlib>
#include <stdexcept>

namespace lasernet::kernels {
namespace {

constexpr CpuFeature kFeatures[] = {kFeatureAvx2,     kFeatureFma,      kFeatureAvx512f,    kFeatureAvx512dq,
                                    kFeatureAvx512bw, kFeatureAvx512vl, kFeatureAvx512Bf16, kFeatureAvx512Vnni};

CpuFeatures isa_features(Isa isa) {
  switch (isa) {
    case Isa::kScalar:
      return 0;
    case Isa::kAvx2:
      return kAvx2Features;
    case Isa::kAvx512:
      return kAllFeatures;
  }
  return 0;
}

Isa highest_isa(CpuFeatures features) {
  if ((features & kAvx512Features) == kAvx512Features) return Isa::kAvx512;
  if ((features & kAvx2Features) == kAvx2Features) return Isa::kAvx2;
  return Isa::kScalar;
}

const char* environment(const char* name) {
  const char* text = std::getenv(name);
  return text != nullptr && *text != '\0' ? text : nullptr;
}

std::atomic<int>& isa_limit() {
  static std::atomic<int> limit{
      static_cast<int>(environment("LASERNET_ISA") != nullptr ? parse_isa(environment("LASERNET_ISA")) : Isa::kAvx512)};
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
    __builtin_cpu_init();
    CpuFeatures f = 0;
    if (__builtin_cpu_supports("avx2")) f |= kFeatureAvx2;
    if (__builtin_cpu_supports("fma")) f |= kFeatureFma;
    if (__builtin_cpu_supports("avx512f")) f |= kFeatureAvx512f;
    if (__builtin_cpu_supports("avx512dq")) f |= kFeatureAvx512dq;
    if (__builtin_cpu_supports("avx512bw")) f |= kFeatureAvx512bw;
    if (__builtin_cpu_supports("avx512vl")) f |= kFeatureAvx512vl;
    if (__builtin_cpu_supports("avx512bf16")) f |= kFeatureAvx512Bf16;
    if (__builtin_cpu_supports("avx512vnni")) f |= kFeatureAvx512Vnni;
    return f;
  }();
  return detected;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::kScalar:
      return "scalar";
    case Isa::kAvx2:
      return "avx2";
    case Isa::kAvx512:
      return "avx512";
  }
  return "unknown";
}

Isa parse_isa(const std::string& text) {
  if (text == "scalar") return Isa::kScalar;
  if (text == "avx2") return Isa::kAvx2;
  if (text == "avx512") return Isa::kAvx512;
  throw std::invalid_argument("unknown ISA '" + text + "': expected scalar, avx2 or avx512");
}

Isa detected_isa() { return highest_isa(detected_features()); }

std::vector<Isa> supported_isas() {
  std::vector<Isa> isas;
  for (int i = 0; i <= static_cast<int>(detected_isa()); ++i) isas.push_back(static_cast<Isa>(i));
  return isas;
}

CpuFeatures active_features() {
  const Isa limit = static_cast<Isa>(isa_limit().load(std::memory_order_relaxed));
  return detected_features() & isa_features(limit) & ~mask().load(std::memory_order_relaxed);
}

Isa active_isa() { return highest_isa(active_features()); }

void set_isa_limit(Isa limit) { isa_limit().store(static_cast<int>(limit), std::memory_order_relaxed); }

void set_feature_mask(CpuFeatures withheld) { mask().store(withheld, std::memory_order_relaxed); }

CpuFeatures feature_mask() { return mask().load(std::memory_order_relaxed); }

}  // namespace lasernet::kernels
