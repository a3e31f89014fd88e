// The plain loops over NHWC (reference::conv_nhwc) as the last implementation of the list: it
// takes any one-sample layer on any CPU, so a layer always has an implementation, and a test can
// compare every other one with it through the same interface.

#include "conv/conv_variant.h"
#include "lasernet/kernels/reference.h"

namespace lasernet::kernels {
namespace {

void run(const ConvLayer& layer, const float* packed, const ConvTensors& t, float*, std::size_t, int) {
  if (!detail::check_run(layer, t, DType::kF32, Layout::kNhwc, "reference")) return;
  reference::conv_nhwc(layer, DType::kF32, packed, packed + layer.weight_floats(), t);
}

}  // namespace

extern const ConvImplementation reference_f32_nhwc;
const ConvImplementation reference_f32_nhwc = {"reference_f32_nhwc",
                                               Layout::kNhwc,
                                               DType::kF32,
                                               0,
                                               detail::one_sample,
                                               detail::weights_and_bias_floats,
                                               detail::pack_weights_and_bias,
                                               detail::no_workspace,
                                               run};

}  // namespace lasernet::kernels
