#include "lasernet/kernels/conv_transpose2d.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "cpu/parallel.h"
#include "cpu/require.h"
#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/gemm.h"

namespace lasernet::kernels {
namespace {

std::int64_t col_rows(const ConvTranspose2dShape& s) { return s.out_channels * s.kernel_h * s.kernel_w; }

std::size_t col_floats(const ConvTranspose2dShape& s) {
  return round_up_to_alignment(static_cast<std::size_t>(col_rows(s) * s.in_h * s.in_w));
}

// Adds every input pixel's contribution (one column of `cols`) into the output planes, then the
// bias and ReLU, for output channels [c0, c1).
void col2im(const ConvTranspose2dShape& s, const float* cols, const ConvEpilogue& e, float* out, std::int64_t c0,
            std::int64_t c1) {
  const std::int64_t oh = s.out_h(), ow = s.out_w(), pixels = s.in_h * s.in_w;
  for (std::int64_t c = c0; c < c1; ++c) {
    float* plane = out + c * oh * ow;
    std::fill(plane, plane + oh * ow, 0.0f);
    for (std::int64_t ky = 0; ky < s.kernel_h; ++ky) {
      for (std::int64_t kx = 0; kx < s.kernel_w; ++kx) {
        const float* col = cols + ((c * s.kernel_h + ky) * s.kernel_w + kx) * pixels;
        for (std::int64_t iy = 0; iy < s.in_h; ++iy) {
          const std::int64_t oy = iy * s.stride_h - s.pad_h + ky;
          if (oy < 0 || oy >= oh) continue;
          float* row = plane + oy * ow;
          const float* src = col + iy * s.in_w;
          for (std::int64_t ix = 0; ix < s.in_w; ++ix) {
            const std::int64_t ox = ix * s.stride_w - s.pad_w + kx;
            if (ox >= 0 && ox < ow) row[ox] += src[ix];
          }
        }
      }
    }
    const float bias = e.bias != nullptr ? e.bias[c] : 0.0f;
    for (std::int64_t i = 0; i < oh * ow; ++i) {
      const float v = plane[i] + bias;
      plane[i] = e.relu && v < 0.0f ? 0.0f : v;
    }
  }
}

}  // namespace

void validate_conv_transpose2d_shape(const ConvTranspose2dShape& s) {
  validate_conv_window(s, "conv_transpose2d");
  detail::require(
      s.output_pad_h >= 0 && s.output_pad_h < s.stride_h && s.output_pad_w >= 0 && s.output_pad_w < s.stride_w,
      "conv_transpose2d", [&] {
        return "output_padding must be smaller than the stride (got " + std::to_string(s.output_pad_h) + "," +
               std::to_string(s.output_pad_w) + " for stride " + std::to_string(s.stride_h) + "," +
               std::to_string(s.stride_w) + ")";
      });
  if (s.in_h > 0 && s.in_w > 0) {
    detail::require(s.out_h() > 0 && s.out_w() > 0, "conv_transpose2d", [&] {
      return "output size " + std::to_string(s.out_h()) + "x" + std::to_string(s.out_w()) + " is not positive";
    });
  }
}

std::size_t conv_transpose2d_workspace_floats(const ConvTranspose2dShape& s, int num_threads) {
  validate_conv_transpose2d_shape(s);
  return col_floats(s) + sgemm_workspace_floats(col_rows(s), s.in_h * s.in_w, s.in_channels, num_threads);
}

void conv_transpose2d(const ConvTranspose2dShape& s, const float* input, const float* weight,
                      const ConvEpilogue& epilogue, const ConvOutput& output, float* workspace,
                      std::size_t workspace_floats, int num_threads) {
  validate_conv_transpose2d_shape(s);
  detail::require(epilogue.residual == nullptr, "conv_transpose2d", "a residual add is not supported");
  const std::int64_t pixels = s.in_h * s.in_w, out_pixels = s.out_h() * s.out_w();
  if (s.batch == 0 || s.out_channels == 0 || pixels == 0) return;
  const std::size_t needed = conv_transpose2d_workspace_floats(s, num_threads);
  detail::require_workspace(workspace, workspace_floats, needed, "conv_transpose2d");
  const std::int64_t out_stride = s.out_channels * out_pixels;
  float* cols = workspace;
  float* gemm_ws = workspace + col_floats(s);
  for (std::int64_t n = 0; n < s.batch; ++n) {
    GemmArgs g;
    g.m = col_rows(s), g.n = pixels, g.k = s.in_channels;
    g.a = weight, g.lda = col_rows(s), g.trans_a = true;  // weight is [in_c, out_c * kh * kw]
    g.b = input + n * s.in_channels * pixels, g.ldb = pixels;
    g.c = cols, g.ldc = pixels;
    sgemm(g, gemm_ws, workspace_floats - col_floats(s), num_threads);
    float* out = output.data + n * out_stride;
    detail::parallel_region(num_threads, [&](const int t, const int nt) {
      col2im(s, cols, epilogue, out, s.out_channels * t / nt, s.out_channels * (t + 1) / nt);
    });
  }
}

}  // namespace lasernet::kernels
