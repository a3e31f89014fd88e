#include "lasernet/kernels/elementwise.h"

#include <cstring>
#include <initializer_list>
#include <stdexcept>
#include <string>

#include "cpu/parallel.h"
#include "cpu/require.h"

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

namespace {

void require_strides(std::int64_t channels, std::int64_t pixels, std::initializer_list<std::int64_t> strides,
                     const char* kernel) {
  detail::require(channels >= 0 && pixels >= 0, kernel, "negative channel or pixel count");
  for (std::int64_t stride : strides) {
    detail::require(stride >= channels, kernel, [&] {
      return "pixel stride " + std::to_string(stride) + " smaller than the " + std::to_string(channels) + " channels";
    });
  }
}

}  // namespace

void relu_nhwc(const float* in, std::int64_t in_stride, float* out, std::int64_t out_stride, std::int64_t channels,
               std::int64_t pixels, int num_threads) {
  require_strides(channels, pixels, {in_stride, out_stride}, "relu");
  detail::parallel_for(num_threads, pixels, [&](std::int64_t p) {
    const float* x = in + p * in_stride;
    float* y = out + p * out_stride;
    for (std::int64_t c = 0; c < channels; ++c) y[c] = x[c] < 0.0f ? 0.0f : x[c];
  });
}

void add_nhwc(const float* a, std::int64_t a_stride, const float* b, std::int64_t b_stride, float* out,
              std::int64_t out_stride, std::int64_t channels, std::int64_t pixels, bool relu_after, int num_threads) {
  require_strides(channels, pixels, {a_stride, b_stride, out_stride}, "add");
  detail::parallel_for(num_threads, pixels, [&](std::int64_t p) {
    const float* x = a + p * a_stride;
    const float* z = b + p * b_stride;
    float* y = out + p * out_stride;
    for (std::int64_t c = 0; c < channels; ++c) {
      const float v = x[c] + z[c];
      y[c] = relu_after && v < 0.0f ? 0.0f : v;
    }
  });
}

void copy_window_nhwc(const void* src, std::int64_t src_stride, std::int64_t channels, std::int64_t src_h,
                      std::int64_t src_w, void* dst, std::int64_t dst_stride, std::int64_t dst_h, std::int64_t dst_w,
                      DType dtype, int num_threads) {
  detail::require(dst_h >= 0 && dst_w >= 0 && dst_h <= src_h && dst_w <= src_w, "copy_window", [&] {
    return "a " + std::to_string(dst_h) + "x" + std::to_string(dst_w) + " window does not fit in a " +
           std::to_string(src_h) + "x" + std::to_string(src_w) + " map";
  });
  require_strides(channels, dst_h * dst_w, {src_stride, dst_stride}, "copy_window");
  const std::int64_t element = static_cast<std::int64_t>(dtype_bytes(dtype));
  const std::size_t bytes = static_cast<std::size_t>(element * channels);
  const char* from = static_cast<const char*>(src);
  char* to = static_cast<char*>(dst);
  detail::parallel_for(num_threads, dst_h, [&](std::int64_t y) {
    for (std::int64_t x = 0; x < dst_w; ++x) {
      if (bytes > 0)
        std::memcpy(to + (y * dst_w + x) * dst_stride * element, from + (y * src_w + x) * src_stride * element, bytes);
    }
  });
}

}  // namespace lasernet::kernels
