#pragma once
// Moving one sample between layouts and element types: the engine's reorders, inserted where a
// producer and a reader disagree (the fp32 NCHW input before the first NHWC convolution, the
// head's output back to NCHW, fp32 <-> bf16 around nodes without a bf16 kernel, and the
// quantizing and dequantizing ones around int8 convolutions).

#include <cstdint>

#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels {

// Where an activation's elements are: NCHW is dense planes; NHWC puts element (y, x, c) at
// (y * width + x) * pixel_stride + c, with pixel_stride >= channels (a slice of a wider tensor).
struct ActivationView {
  Layout layout = Layout::kNchw;
  DType dtype = DType::kF32;
  std::int64_t pixel_stride = 0;  // NHWC only
  const float* scales = nullptr;  // u8, s8: what one unit of each channel is worth
};

// Copies `channels` x `height` x `width` elements from src to dst, converting each to dst's type
// (to bf16 by float_to_bf16: round to nearest even; from u8 or s8 to its value, q * scale of its
// channel, in fp32; to u8 or s8 by kernels::quantize with 1 / dst's scale of the channel).
// Throws std::invalid_argument for an NHWC pixel stride smaller than the channels or a quantized
// type without scales or with one that is not finite and positive.
void reorder(const void* src, const ActivationView& src_view, void* dst, const ActivationView& dst_view,
             std::int64_t channels, std::int64_t height, std::int64_t width, int num_threads);

}  // namespace lasernet::kernels
