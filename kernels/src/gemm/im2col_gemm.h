#pragma once
// SGEMM whose B operand is the im2col matrix of one convolution sample, packed straight from the
// image instead of being written out first. Internal to the kernels: conv2d is its caller.

#include <cstddef>

#include "lasernet/kernels/conv2d.h"
#include "lasernet/kernels/gemm.h"

namespace lasernet::kernels::detail {

struct Im2colSource {
  const float* input = nullptr;  // one sample: in_channels planes of in_h x in_w
  Conv2dShape shape;
};

// C = A * im2col(input), then the epilogue. args.b and args.ldb are not read; args.k must be the
// shape's patch_size() and args.n its out_h() * out_w(). Same workspace as sgemm for these sizes.
void sgemm_im2col(const GemmArgs& args, const Im2colSource& b, float* workspace, std::size_t workspace_floats,
                  int num_threads);

}  // namespace lasernet::kernels::detail
