// One LaserNet residual-block layer (3x3 convolution with bias, residual and ReLU) behind a C ABI,
// compiled against one build of the kernels. lasernet_ab_conv2d loads two such modules, from two
// builds, and runs them alternately in one process: on a VM whose speed drifts by 5-15% between
// runs, that is the only way a 5% change shows (tools/scripts/ab-conv2d.sh).
#include <cstdint>
#include <exception>
#include <memory>
#include <random>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv2d.h"

namespace {

using lasernet::kernels::AlignedBuffer;

struct Layer {
  lasernet::kernels::Conv2dShape shape;
  AlignedBuffer input, weight, bias, residual, output, workspace;
  int threads = 1;
};

// The same seeded values in every module, so both builds multiply the same numbers.
AlignedBuffer seeded(std::size_t n, unsigned seed) {
  AlignedBuffer buf(n);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) buf[i] = dist(rng);
  return buf;
}

}  // namespace

extern "C" {

// Null when the shape is impossible or memory runs out.
void* lasernet_ab_layer_create(int channels, int height, int width, int stride_w, int threads) noexcept {
  try {
    auto layer = std::make_unique<Layer>();
    auto& s = layer->shape;
    s.in_channels = s.out_channels = channels, s.in_h = height, s.in_w = width;
    s.kernel_h = s.kernel_w = 3, s.pad_h = s.pad_w = 1, s.stride_w = stride_w;
    const std::size_t in = static_cast<std::size_t>(channels) * height * width;
    const std::size_t out = static_cast<std::size_t>(channels) * s.out_h() * s.out_w();
    layer->input = seeded(in, 1);
    layer->weight = seeded(static_cast<std::size_t>(channels) * s.patch_size(), 2);
    layer->bias = seeded(channels, 3);
    layer->residual = seeded(out, 4);
    layer->output = AlignedBuffer(out);
    layer->workspace = AlignedBuffer(lasernet::kernels::conv2d_workspace_floats(s, threads));
    layer->threads = threads;
    return layer.release();
  } catch (const std::exception&) {
    return nullptr;
  }
}

double lasernet_ab_layer_flops(const void* handle) noexcept {
  const auto& s = static_cast<const Layer*>(handle)->shape;
  return 2.0 * static_cast<double>(s.out_channels) * static_cast<double>(s.patch_size()) *
         static_cast<double>(s.out_h() * s.out_w());
}

// 0 on success, 1 when conv2d rejected its arguments.
int lasernet_ab_layer_run(void* handle) noexcept {
  auto* layer = static_cast<Layer*>(handle);
  try {
    const lasernet::kernels::ConvEpilogue epilogue{layer->bias.data(), layer->residual.data(), 0, true};
    lasernet::kernels::conv2d(layer->shape, layer->input.data(), layer->weight.data(), epilogue,
                              {layer->output.data(), 0}, layer->workspace.data(), layer->workspace.size(),
                              layer->threads);
    return 0;
  } catch (const std::exception&) {
    return 1;
  }
}

void lasernet_ab_layer_destroy(void* handle) noexcept { delete static_cast<Layer*>(handle); }

}  // extern "C"
