#include "lasernet/kernels/conv2d.h"

#include <cstring>
#include <stdexcept>
#include <string>

#include "cpu/parallel.h"
#include "cpu/require.h"
#include "im2col_gemm.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/gemm.h"
#include "shifted_rows_gemm.h"

namespace lasernet::kernels {
namespace {

bool is_direct_gemm(const Conv2dShape& s) {
  return s.kernel_h == 1 && s.kernel_w == 1 && s.stride_h == 1 && s.stride_w == 1 && s.pad_h == 0 && s.pad_w == 0;
}

std::int64_t padded_h(const Conv2dShape& s) { return s.in_h + 2 * s.pad_h; }
std::int64_t padded_w(const Conv2dShape& s) { return s.in_w + 2 * s.pad_w; }

// The zero-padded copy of one sample and its zero tail, rounded up so the GEMM's workspace after
// it stays 64-byte aligned.
std::size_t padded_input_floats(const Conv2dShape& s) {
  const std::int64_t floats = s.in_channels * padded_h(s) * padded_w(s) + detail::shifted_rows_tail_floats(s.kernel_w);
  return round_up_to_alignment(static_cast<std::size_t>(floats));
}

void pad_input(const Conv2dShape& s, const float* input, float* padded, int num_threads) {
  const std::int64_t width = padded_w(s), plane = padded_h(s) * width;
  const std::size_t row_bytes = sizeof(float) * static_cast<std::size_t>(s.in_w);
  const std::size_t border_bytes = sizeof(float) * static_cast<std::size_t>(s.pad_w);
  const std::size_t band_bytes = sizeof(float) * static_cast<std::size_t>(s.pad_h * width);
  detail::parallel_for(num_threads, s.in_channels, [&](std::int64_t channel) {
    float* out = padded + channel * plane;
    const float* in = input + channel * s.in_h * s.in_w;
    std::memset(out, 0, band_bytes);
    for (std::int64_t y = 0; y < s.in_h; ++y) {
      float* row = out + (s.pad_h + y) * width;
      std::memset(row, 0, border_bytes);
      // An input 0 wide may be null, and memcpy must not see a null pointer even for 0 bytes.
      if (row_bytes > 0) std::memcpy(row + s.pad_w, in + y * s.in_w, row_bytes);
      std::memset(row + s.pad_w + s.in_w, 0, border_bytes);
    }
    std::memset(out + (s.pad_h + s.in_h) * width, 0, band_bytes);
  });
  const std::size_t tail = padded_input_floats(s) - static_cast<std::size_t>(s.in_channels * plane);
  std::memset(padded + s.in_channels * plane, 0, sizeof(float) * tail);
}

// Stride-1 layers read the im2col matrix as shifted rows of a padded copy of the input
// (shifted_rows_gemm.h); a 1x1 unpadded one multiplies the input itself.
bool uses_shifted_rows(const Conv2dShape& s) {
  return s.stride_h == 1 && s.stride_w == 1 && !is_direct_gemm(s) && s.patch_size() > 0;
}

}  // namespace

void validate_conv_window(const ConvWindow& s, const char* kernel) {
  detail::require(s.batch >= 0 && s.in_channels >= 0 && s.out_channels >= 0 && s.in_h >= 0 && s.in_w >= 0, kernel,
                  "negative batch, channel or input size");
  detail::require(s.kernel_h >= 1 && s.kernel_w >= 1, kernel, "kernel size must be at least 1");
  detail::require(s.stride_h >= 1 && s.stride_w >= 1, kernel, "stride must be at least 1");
  detail::require(s.pad_h >= 0 && s.pad_w >= 0, kernel, "padding must not be negative");
}

void validate_conv2d_shape(const Conv2dShape& s) {
  validate_conv_window(s, "conv2d");
  detail::require(s.in_h + 2 * s.pad_h >= s.kernel_h && s.in_w + 2 * s.pad_w >= s.kernel_w, "conv2d", [&] {
    return "kernel " + std::to_string(s.kernel_h) + "x" + std::to_string(s.kernel_w) + " larger than padded input " +
           std::to_string(s.in_h + 2 * s.pad_h) + "x" + std::to_string(s.in_w + 2 * s.pad_w);
  });
}

std::size_t conv2d_workspace_floats(const Conv2dShape& s, int num_threads) {
  validate_conv2d_shape(s);
  if (uses_shifted_rows(s)) {
    return padded_input_floats(s) +
           detail::shifted_rows_workspace_floats(s.out_channels, s.out_h() * padded_w(s), s.patch_size(), num_threads);
  }
  return sgemm_workspace_floats(s.out_channels, s.out_h() * s.out_w(), s.patch_size(), num_threads);
}

void conv2d(const Conv2dShape& s, const float* input, const float* weight, const ConvEpilogue& epilogue,
            const ConvOutput& output, float* workspace, std::size_t workspace_floats, int num_threads) {
  validate_conv2d_shape(s);
  const std::int64_t pixels = s.out_h() * s.out_w();
  if (s.batch == 0 || s.out_channels == 0 || pixels == 0) return;
  const std::size_t needed = conv2d_workspace_floats(s, num_threads);
  detail::require_workspace(workspace, workspace_floats, needed, "conv2d");
  const std::int64_t sample_floats = s.out_channels * pixels;
  const bool direct = is_direct_gemm(s), shifted = uses_shifted_rows(s);
  for (std::int64_t n = 0; n < s.batch; ++n) {
    const float* in = input + n * s.in_channels * s.in_h * s.in_w;
    GemmArgs g;
    g.m = s.out_channels, g.n = pixels, g.k = s.patch_size();
    g.a = weight, g.lda = s.patch_size();
    g.c = output.data + n * sample_floats, g.ldc = pixels;
    g.epilogue.bias = epilogue.bias;
    g.epilogue.relu = epilogue.relu;
    if (epilogue.residual != nullptr) {
      g.epilogue.residual = epilogue.residual + n * sample_floats;
      g.epilogue.ldr = pixels;
    }
    if (direct) {
      g.b = in, g.ldb = pixels;
      sgemm(g, workspace, workspace_floats, num_threads);
    } else if (shifted) {
      const std::size_t padded_floats = padded_input_floats(s);
      pad_input(s, in, workspace, num_threads);
      const detail::ShiftedRowsSource rows{workspace, padded_h(s), padded_w(s), s.kernel_h, s.kernel_w};
      detail::sgemm_shifted_rows(g, rows, workspace + padded_floats, workspace_floats - padded_floats, num_threads);
    } else {
      detail::sgemm_im2col(g, detail::Im2colSource{in, s}, workspace, workspace_floats, num_threads);
    }
  }
}

}  // namespace lasernet::kernels
