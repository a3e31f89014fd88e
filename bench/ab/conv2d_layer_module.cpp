// One LaserNet residual-block layer (3x3 convolution with bias, residual and ReLU) behind a C ABI,
// compiled against one build of the kernels. lasernet_ab_conv2d loads two such modules, from two
// builds, and runs them alternately in one process on the same buffers: on a VM whose speed
// drifts by 5-15% between runs, that is the only way a 5% change shows (tools/scripts/ab-conv2d.sh).
#include <cstddef>
#include <exception>

#include "lasernet/kernels/conv2d.h"

namespace {

lasernet::kernels::Conv2dShape layer_shape(int channels, int height, int width, int stride_w) {
  lasernet::kernels::Conv2dShape s;
  s.in_channels = s.out_channels = channels, s.in_h = height, s.in_w = width;
  s.kernel_h = s.kernel_w = 3, s.pad_h = s.pad_w = 1, s.stride_w = stride_w;
  return s;
}

}  // namespace

extern "C" {

// 0 when the shape is impossible.
std::size_t lasernet_ab_conv2d_workspace_floats(int channels, int height, int width, int stride_w,
                                                int threads) noexcept {
  try {
    return lasernet::kernels::conv2d_workspace_floats(layer_shape(channels, height, width, stride_w), threads);
  } catch (const std::exception&) {
    return 0;
  }
}

// 0 on success, 1 when conv2d rejected its arguments. weight is [channels, channels, 3, 3]; the
// output and the residual are channels x height x ceil(width / stride_w).
int lasernet_ab_conv2d_run(int channels, int height, int width, int stride_w, int threads, const float* input,
                           const float* weight, const float* bias, const float* residual, float* output,
                           float* workspace, std::size_t workspace_floats) noexcept {
  try {
    // Field by field, so this compiles to the same call against older kernels, whose epilogue had
    // a residual batch stride before relu.
    lasernet::kernels::ConvEpilogue epilogue;
    epilogue.bias = bias;
    epilogue.residual = residual;
    epilogue.relu = true;
    lasernet::kernels::conv2d(layer_shape(channels, height, width, stride_w), input, weight, epilogue, {output},
                              workspace, workspace_floats, threads);
    return 0;
  } catch (const std::exception&) {
    return 1;
  }
}

}  // extern "C"
