#pragma once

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

}  // namespace lasernet::kernels::detail
