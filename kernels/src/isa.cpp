#include "lasernet/kernels/isa.h"

#include <atomic>
#include <cstdlib>
#include <stdexcept>

namespace lasernet::kernels {
namespace {

Isa min_isa(Isa a, Isa b) { return static_cast<int>(a) < static_cast<int>(b) ? a : b; }

Isa limit_from_environment() {
  const char* text = std::getenv("LASERNET_ISA");
  if (text == nullptr || *text == '\0') return Isa::kAvx512;
  return parse_isa(text);
}

std::atomic<int>& isa_limit() {
  static std::atomic<int> limit{static_cast<int>(limit_from_environment())};
  return limit;
}

}  // namespace

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return "scalar";
    case Isa::kAvx2: return "avx2";
    case Isa::kAvx512: return "avx512";
  }
  return "unknown";
}

Isa parse_isa(const std::string& text) {
  if (text == "scalar") return Isa::kScalar;
  if (text == "avx2") return Isa::kAvx2;
  if (text == "avx512") return Isa::kAvx512;
  throw std::invalid_argument("unknown ISA '" + text + "': expected scalar, avx2 or avx512");
}

Isa detected_isa() {
  static const Isa detected = [] {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("fma")) {
      return Isa::kAvx512;
    }
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return Isa::kAvx2;
    return Isa::kScalar;
  }();
  return detected;
}

std::vector<Isa> supported_isas() {
  std::vector<Isa> isas;
  for (int i = 0; i <= static_cast<int>(detected_isa()); ++i) isas.push_back(static_cast<Isa>(i));
  return isas;
}

Isa active_isa() {
  return min_isa(detected_isa(), static_cast<Isa>(isa_limit().load(std::memory_order_relaxed)));
}

void set_isa_limit(Isa limit) { isa_limit().store(static_cast<int>(limit), std::memory_order_relaxed); }

}  // namespace lasernet::kernels
