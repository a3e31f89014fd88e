#include "lasernet/kernels/conv2d.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "lasernet/kernels/gemm.h"
#include "parallel.h"
#include "require.h"

namespace lasernet::kernels {
namespace {

// im2col and the GEMM run over strips of this many output pixels, so the im2col matrix of a strip
// (patch_size x strip, 7 MB for a 64-channel 3x3 layer) stays in the last-level cache instead of
// making a 75 MB round trip through memory at 64 x 512.
constexpr std::int64_t kPixelStrip = 3072;

// ceil(a / b) for b > 0, with negative a giving 0 (no column can start before the first).
std::int64_t ceil_div_nonneg(std::int64_t a, std::int64_t b) { return a <= 0 ? 0 : (a + b - 1) / b; }

bool is_direct_gemm(const Conv2dShape& s) {
  return s.kernel_h == 1 && s.kernel_w == 1 && s.stride_h == 1 && s.stride_w == 1 && s.pad_h == 0 && s.pad_w == 0;
}

std::int64_t strip_width(const Conv2dShape& s) { return std::min(kPixelStrip, s.out_h() * s.out_w()); }

// Floats of the im2col strip at the front of the workspace, padded so the GEMM's part stays
// 64-byte aligned; none for layers that skip im2col.
std::size_t im2col_floats(const Conv2dShape& s) {
  if (is_direct_gemm(s)) return 0;
  return static_cast<std::size_t>((s.patch_size() * strip_width(s) + 15) / 16 * 16);
}

// Rows [0, patch_size) x pixels [q0, q0 + width) of the im2col matrix of one sample, row-major.
void im2col_strip(const Conv2dShape& s, const float* input, std::int64_t q0, std::int64_t width, float* cols,
                  int num_threads) {
  const std::int64_t ow = s.out_w(), rows = s.patch_size();
  detail::parallel_for(num_threads, rows, [&](std::int64_t r) {
    const std::int64_t c = r / (s.kernel_h * s.kernel_w), ky = (r / s.kernel_w) % s.kernel_h, kx = r % s.kernel_w;
    const float* plane = input + c * s.in_h * s.in_w;
    float* dst = cols + r * width;
    std::int64_t q = q0;
    while (q < q0 + width) {
      const std::int64_t oy = q / ow, ox0 = q % ow;
      const std::int64_t run = std::min(ow - ox0, q0 + width - q);
      const std::int64_t iy = oy * s.stride_h - s.pad_h + ky;
      float* out = dst + (q - q0);
      if (iy < 0 || iy >= s.in_h) {
        std::fill(out, out + run, 0.0f);
      } else {
        // Columns ox whose source ix = ox * stride - pad + kx lies inside the row: [lo, hi).
        const std::int64_t shift = kx - s.pad_w;
        const std::int64_t lo = std::clamp<std::int64_t>(ceil_div_nonneg(-shift, s.stride_w), ox0, ox0 + run);
        const std::int64_t hi = std::clamp<std::int64_t>(ceil_div_nonneg(s.in_w - shift, s.stride_w), lo, ox0 + run);
        const float* row = plane + iy * s.in_w;
        std::fill(out, out + (lo - ox0), 0.0f);
        if (s.stride_w == 1) {
          std::copy(row + lo + shift, row + hi + shift, out + (lo - ox0));
        } else {
          for (std::int64_t ox = lo; ox < hi; ++ox) out[ox - ox0] = row[ox * s.stride_w + shift];
        }
        std::fill(out + (hi - ox0), out + run, 0.0f);
      }
      q += run;
    }
  });
}

}  // namespace

void validate_conv_window(const ConvWindow& s, const char* kernel) {
  const auto check = [kernel](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string(kernel) + ": " + what);
  };
  check(s.batch >= 0 && s.in_channels >= 0 && s.out_channels >= 0 && s.in_h >= 0 && s.in_w >= 0,
        "negative batch, channel or input size");
  check(s.kernel_h >= 1 && s.kernel_w >= 1, "kernel size must be at least 1");
  check(s.stride_h >= 1 && s.stride_w >= 1, "stride must be at least 1");
  check(s.pad_h >= 0 && s.pad_w >= 0, "padding must not be negative");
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
  const std::int64_t pixels = s.out_h() * s.out_w();
  if (is_direct_gemm(s)) return sgemm_workspace_floats(s.out_channels, pixels, s.in_channels, num_threads);
  return im2col_floats(s) + sgemm_workspace_floats(s.out_channels, strip_width(s), s.patch_size(), num_threads);
}

void conv2d(const Conv2dShape& s, const float* input, const float* weight, const ConvEpilogue& epilogue,
            const ConvOutput& output, float* workspace, std::size_t workspace_floats, int num_threads) {
  validate_conv2d_shape(s);
  const std::int64_t pixels = s.out_h() * s.out_w();
  if (s.batch == 0 || s.out_channels == 0 || pixels == 0) return;
  const std::size_t needed = conv2d_workspace_floats(s, num_threads);
  detail::require(workspace != nullptr && workspace_floats >= needed, "conv2d", [&] {
    return "workspace of " + std::to_string(workspace_floats) + " floats, need " + std::to_string(needed);
  });
  const std::int64_t out_stride = output.batch_stride != 0 ? output.batch_stride : s.out_channels * pixels;
  const std::int64_t res_stride =
      epilogue.residual_batch_stride != 0 ? epilogue.residual_batch_stride : s.out_channels * pixels;
  const bool direct = is_direct_gemm(s);
  const std::int64_t width = direct ? pixels : strip_width(s);
  const std::size_t cols_floats = im2col_floats(s);
  float* cols = workspace;
  float* gemm_ws = workspace + cols_floats;
  const std::size_t gemm_ws_floats = workspace_floats - cols_floats;

  for (std::int64_t n = 0; n < s.batch; ++n) {
    const float* in = input + n * s.in_channels * s.in_h * s.in_w;
    for (std::int64_t q0 = 0; q0 < pixels; q0 += width) {
      const std::int64_t w = std::min(width, pixels - q0);
      GemmArgs g;
      g.m = s.out_channels, g.n = w, g.k = s.patch_size();
      g.a = weight, g.lda = s.patch_size();
      if (direct) {
        g.b = in + q0, g.ldb = pixels;
      } else {
        im2col_strip(s, in, q0, w, cols, num_threads);
        g.b = cols, g.ldb = w;
      }
      g.c = output.data + n * out_stride + q0, g.ldc = pixels;
      g.epilogue.bias = epilogue.bias;
      g.epilogue.relu = epilogue.relu;
      if (epilogue.residual != nullptr) {
        g.epilogue.residual = epilogue.residual + n * res_stride + q0;
        g.epilogue.ldr = pixels;
      }
      sgemm(g, gemm_ws, gemm_ws_floats, num_threads);
    }
  }
}

}  // namespace lasernet::kernels
