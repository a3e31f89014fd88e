#pragma once

#include <cstdint>

#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels {

// out[i] = max(in[i], 0), NaN kept; `out` may equal `in`.
void relu(const float* in, float* out, std::int64_t count, int num_threads);

// out[i] = a[i] + b[i], then ReLU if asked; `out` may equal `a` or `b`.
void add(const float* a, const float* b, float* out, std::int64_t count, bool relu_after, int num_threads);

// Copies the top-left dst_h x dst_w window of each of `channels` src_h x src_w planes into
// contiguous dst_h x dst_w planes: cropping an up-sampled map to the size of the map it joins.
void copy_window(const float* src, std::int64_t channels, std::int64_t src_h, std::int64_t src_w, float* dst,
                 std::int64_t dst_h, std::int64_t dst_w, int num_threads);

// The same over NHWC samples of `pixels` pixels whose channels sit `*_stride` floats apart per pixel
// (conv_implementations.h); a stride above `channels` reads or writes a channel slice.
void relu_nhwc(const float* in, std::int64_t in_stride, float* out, std::int64_t out_stride, std::int64_t channels,
               std::int64_t pixels, int num_threads);
void add_nhwc(const float* a, std::int64_t a_stride, const float* b, std::int64_t b_stride, float* out,
              std::int64_t out_stride, std::int64_t channels, std::int64_t pixels, bool relu_after, int num_threads);
// The window copy moves elements of any type unchanged; its strides count elements of `dtype`.
void copy_window_nhwc(const void* src, std::int64_t src_stride, std::int64_t channels, std::int64_t src_h,
                      std::int64_t src_w, void* dst, std::int64_t dst_stride, std::int64_t dst_h, std::int64_t dst_w,
                      DType dtype, int num_threads);

}  // namespace lasernet::kernels
