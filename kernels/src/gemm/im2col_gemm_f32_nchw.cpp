// The explicit im2col + SGEMM convolution over NCHW activations (conv2d.h, conv_transpose2d.h):
// the generic candidate, which takes any one-sample layer. Its GEMM micro-kernel is the first of
// gemm.cpp's list whose CPU features are active.

#include "conv/conv_variant.h"
#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/conv_transpose2d.h"

namespace lasernet::kernels {
namespace {

std::size_t workspace_floats(const ConvLayer& layer, int num_threads) {
  return layer.transposed ? conv_transpose2d_workspace_floats(layer.window, num_threads)
                          : conv2d_workspace_floats(layer.conv_shape(), num_threads);
}

void run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float* workspace,
         std::size_t workspace_floats, int num_threads) {
  if (!detail::check_run(layer, t, DType::kF32, Layout::kNchw, "gemm")) return;
  ConvEpilogue e;
  e.bias = packed + layer.weight_floats();
  e.residual = static_cast<const float*>(t.residual);
  e.relu = t.relu;
  const float* input = static_cast<const float*>(t.input);
  float* output = static_cast<float*>(t.output);
  if (layer.transposed) {
    conv_transpose2d(layer.window, input, packed, e, {output}, workspace, workspace_floats, num_threads);
  } else {
    conv2d(layer.conv_shape(), input, packed, e, {output}, workspace, workspace_floats, num_threads);
  }
}

}  // namespace

extern const ConvImplementation im2col_gemm_f32_nchw;
const ConvImplementation im2col_gemm_f32_nchw = {"im2col_gemm_f32_nchw",
                                                 Layout::kNchw,
                                                 DType::kF32,
                                                 0,
                                                 detail::one_sample,
                                                 detail::weights_and_bias_floats,
                                                 detail::pack_weights_and_bias,
                                                 workspace_floats,
                                                 run};

}  // namespace lasernet::kernels
