#pragma once

#include <cstddef>
#include <cstdint>

namespace lasernet::kernels {

// What a convolution and a transposed convolution (dilation 1, groups 1) over NCHW tensors share:
// the input, the output channels and the sliding window.
struct ConvWindow {
  std::int64_t batch = 1;
  std::int64_t in_channels = 0, in_h = 0, in_w = 0;
  std::int64_t out_channels = 0;
  std::int64_t kernel_h = 1, kernel_w = 1;
  std::int64_t stride_h = 1, stride_w = 1;
  std::int64_t pad_h = 0, pad_w = 0;
};

// Throws std::invalid_argument, prefixed with `kernel`, naming the first field of the window that
// is impossible (negative size, kernel or stride below 1, negative padding).
void validate_conv_window(const ConvWindow& window, const char* kernel);

// A 2-D convolution with PyTorch's Conv2d semantics.
struct Conv2dShape : ConvWindow {
  std::int64_t out_h() const { return (in_h + 2 * pad_h - kernel_h) / stride_h + 1; }
  std::int64_t out_w() const { return (in_w + 2 * pad_w - kernel_w) / stride_w + 1; }
  // Columns of the im2col matrix: in_channels * kernel_h * kernel_w.
  std::int64_t patch_size() const { return in_channels * kernel_h * kernel_w; }
};

// Where a producer writes: samples of contiguous channel planes. A channel slice of a one-sample
// concatenation is its first plane's address, which is how the engine concatenates in place.
struct ConvOutput {
  float* data = nullptr;
};

// What a producer fuses into its store.
struct ConvEpilogue {
  const float* bias = nullptr;      // out_channels values, or null
  const float* residual = nullptr;  // same shape as the output, or null
  bool relu = false;
};

// Throws std::invalid_argument naming the first field that makes the shape impossible.
void validate_conv2d_shape(const Conv2dShape& shape);

std::size_t conv2d_workspace_floats(const Conv2dShape& shape, int num_threads);

// output = relu?(conv(input, weight) + bias + residual). weight is [out_c, in_c, kh, kw]. A GEMM of
// the weights with the im2col matrix, which is never stored: with stride 1, its rows are read in
// place as shifted rows of a zero-padded copy of the input that the workspace holds; with other
// strides, its panels are packed straight from the input; 1x1 stride-1 unpadded convolutions
// multiply the input itself. Allocates nothing.
void conv2d(const Conv2dShape& shape, const float* input, const float* weight, const ConvEpilogue& epilogue,
            const ConvOutput& output, float* workspace, std::size_t workspace_floats, int num_threads);

}  // namespace lasernet::kernels
