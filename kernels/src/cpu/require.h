#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace lasernet::kernels::detail {

// Kernels validate their arguments on every call, inside the inference hot path, which must not
// allocate: the message is built only once a check has failed.
template <typename Message>
void require(bool ok, const char* kernel, Message&& message) {
  if (!ok) throw std::invalid_argument(std::string(kernel) + ": " + std::string(message()));
}

inline void require(bool ok, const char* kernel, const char* message) {
  if (!ok) throw std::invalid_argument(std::string(kernel) + ": " + message);
}

// The caller's workspace: at least `needed` floats, starting on a 64-byte line.
inline void require_workspace(const float* workspace, std::size_t workspace_floats, std::size_t needed,
                              const char* kernel) {
  require(workspace != nullptr && workspace_floats >= needed, kernel, [&] {
    return "workspace of " + std::to_string(workspace_floats) + " floats, need " + std::to_string(needed);
  });
  require(reinterpret_cast<std::uintptr_t>(workspace) % 64 == 0, kernel, "workspace is not 64-byte aligned");
}

// A quantized tensor's `count` per-channel scales, present and each finite and positive: a 0, NaN
// or infinity would make every value it touches 0, NaN or infinite.
inline void require_scales(const float* scales, std::int64_t count, const char* kernel, const char* which) {
  require(scales != nullptr, kernel, [&] { return std::string("the ") + which + " scales are missing"; });
  for (std::int64_t i = 0; i < count; ++i)
    require(std::isfinite(scales[i]) && scales[i] > 0.0f, kernel, [&] {
      return std::string("the ") + which + " scale of channel " + std::to_string(i) + " is " +
             std::to_string(scales[i]) + ": a quantized tensor's scale must be finite and positive";
    });
}

}  // namespace lasernet::kernels::detail
