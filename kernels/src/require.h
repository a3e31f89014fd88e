#pragma once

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

}  // namespace lasernet::kernels::detail
