#pragma once
// What the two oneDNN peer programs share: a random-weight model of a configuration written where
// the engine can load it, and a layer's oneDNN primitive (the clock and the --threads list are
// timing_and_lists.h's).

#include <unistd.h>

#include <filesystem>
#include <oneapi/dnnl/dnnl.hpp>
#include <random>
#include <string>

#include "lasernet/kernels/conv_implementations.h"
#include "random_model.h"
#include "timing_and_lists.h"

namespace lasernet::bench {

// Writes a random-weight model of `config_json` to the temporary directory and returns its path;
// the caller removes it once loaded.
inline std::string write_temporary_random_model(const std::string& config_json, const std::string& tag) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("lasernet-" + tag + "-" + std::to_string(::getpid()) + ".lnw"))
          .string();
  write_random_model(config_json, path, 7);
  return path;
}

// Whether oneDNN's Winograd can take `layer`: its algorithm is a 3x3 stride-1 convolution's.
inline bool winograd_shape(const kernels::ConvLayer& layer) {
  const auto& w = layer.window;
  return !layer.transposed && w.kernel_h == 3 && w.kernel_w == 3 && w.stride_h == 1 && w.stride_w == 1;
}

// A convolution or transposed convolution primitive for `layer` with bias, and the formats oneDNN
// chose where `src` or `dst` say `any`; the weights' format is always oneDNN's choice.
struct OneDnnConvolution {
  dnnl::primitive primitive;
  dnnl::memory::desc src, weights, dst, bias;
  std::string impl;  // oneDNN's implementation name
};

// `sum` adds the destination's contents before the ReLU (a residual summed in place). The weights
// take src's data type (bf16 for a bf16 primitive); the bias stays f32, as the engine's does.
// `onednn_algorithm` is convolution_direct or convolution_winograd (a convolution's; a deconvolution is
// always direct); oneDNN throws dnnl::error where it has no implementation of it for the layer.
inline OneDnnConvolution make_onednn_convolution(
    const dnnl::engine& engine, const kernels::ConvLayer& layer, const dnnl::memory::desc& src,
    const dnnl::memory::desc& dst, bool sum, bool relu,
    dnnl::algorithm onednn_algorithm = dnnl::algorithm::convolution_direct) {
  using namespace dnnl;
  const auto& w = layer.window;
  // oneDNN takes a deconvolution's weights as [out, in, kh, kw] too (it reorders them itself).
  const memory::desc weights_any({w.out_channels, w.in_channels, w.kernel_h, w.kernel_w}, src.data_type(),
                                 memory::format_tag::any);
  const memory::desc bias({w.out_channels}, memory::data_type::f32, memory::format_tag::a);
  const memory::dims strides{w.stride_h, w.stride_w}, pad_l{w.pad_h, w.pad_w};
  // ConvTranspose2d's output_padding is extra padding on the bottom/right of oneDNN's output.
  const memory::dims pad_r = layer.transposed ? memory::dims{w.pad_h - w.output_pad_h, w.pad_w - w.output_pad_w}
                                              : memory::dims{w.pad_h, w.pad_w};
  post_ops ops;
  if (sum) ops.append_sum(1.0f);
  if (relu) ops.append_eltwise(1.0f, algorithm::eltwise_relu, 0.0f, 0.0f);
  primitive_attr attr;
  attr.set_post_ops(ops);
  const auto finish = [&](const auto& pd, primitive p) {
    return OneDnnConvolution{std::move(p), pd.src_desc(), pd.weights_desc(), pd.dst_desc(), bias, pd.impl_info_str()};
  };
  if (layer.transposed) {
    const deconvolution_forward::desc d(prop_kind::forward_inference, algorithm::deconvolution_direct, src, weights_any,
                                        bias, dst, strides, pad_l, pad_r);
    const deconvolution_forward::primitive_desc pd(d, attr, engine);
    return finish(pd, deconvolution_forward(pd));
  }
  const convolution_forward::desc d(prop_kind::forward_inference, onednn_algorithm, src, weights_any, bias, dst,
                                    strides, pad_l, pad_r);
  const convolution_forward::primitive_desc pd(d, attr, engine);
  return finish(pd, convolution_forward(pd));
}

// The oneDNN data type of an engine element type.
inline dnnl::memory::data_type onednn_type(kernels::DType dtype) {
  return dtype == kernels::DType::kBf16 ? dnnl::memory::data_type::bf16 : dnnl::memory::data_type::f32;
}

// Uniform values in [-scale, scale] in a oneDNN memory of f32 or bf16 elements.
inline void fill_onednn_memory(dnnl::memory& m, unsigned seed, float scale) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  const std::size_t bytes = m.get_desc().get_size();
  if (m.get_desc().data_type() == dnnl::memory::data_type::bf16) {
    auto* p = static_cast<kernels::Bf16*>(m.get_data_handle());
    for (std::size_t i = 0; i < bytes / sizeof(kernels::Bf16); ++i) p[i] = kernels::float_to_bf16(u(rng));
  } else {
    auto* p = static_cast<float*>(m.get_data_handle());
    for (std::size_t i = 0; i < bytes / sizeof(float); ++i) p[i] = u(rng);
  }
}

}  // namespace lasernet::bench
