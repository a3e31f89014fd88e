#include "lasernet/kernels/elementwise.h"

#include <cstring>
#include <stdexcept>
#include <string>

#include "parallel.h"
#include "require.h"

namespace lasernet::kernels {

// These are memory-bound: the compiler's baseline vectorization already runs at memory speed, so
// they are parallel loops rather than per-ISA kernels.

void relu(const float* in, float* out, std::int64_t count, int num_threads) {
  detail::require(count >= 0, "relu", "negative count");
  detail::parallel_for(num_threads, count, [&](std::int64_t i) { out[i] = in[i] < 0.0f ? 0.0f : in[i]; });
}

void add(const float* a, const float* b, float* out, std::int64_t count, bool relu_after, int num_threads) {
  detail::require(count >= 0, "add", "negative count");
  detail::parallel_for(num_threads, count, [&](std::int64_t i) {
    const float v = a[i] + b[i];
    out[i] = relu_after && v < 0.0f ? 0.0f : v;
  });
}

void copy_window(const float* src, std::int64_t channels, std::int64_t src_h, std::int64_t src_w, float* dst,
                 std::int64_t dst_h, std::int64_t dst_w, int num_threads) {
  detail::require(channels >= 0 && dst_h >= 0 && dst_w >= 0 && dst_h <= src_h && dst_w <= src_w, "copy_window", [&] {
    return "a " + std::to_string(dst_h) + "x" + std::to_string(dst_w) + " window does not fit in a " +
           std::to_string(src_h) + "x" + std::to_string(src_w) + " plane (or channels < 0)";
  });
  detail::parallel_for(num_threads, channels, [&](std::int64_t c) {
    for (std::int64_t y = 0; y < dst_h; ++y) {
      std::memcpy(dst + (c * dst_h + y) * dst_w, src + (c * src_h + y) * src_w,
                  sizeof(float) * static_cast<std::size_t>(dst_w));
    }
  });
}

}  // namespace lasernet::kernels
