#include <algorithm>
#include <string>

#include "conv/conv_variant.h"
#include "cpu/require.h"
#include "winograd/winograd_f4x3.h"

namespace lasernet::kernels::detail::winograd {

using brgemm::round_up;

Problem problem_of(const ConvLayer& layer) {
  const ConvTranspose2dShape& w = layer.window;
  Problem p;
  p.in_c = w.in_channels, p.in_h = w.in_h, p.in_w = w.in_w;
  p.out_c = w.out_channels, p.out_h = layer.out_h(), p.out_w = layer.out_w();
  p.pad_h = w.pad_h, p.pad_w = w.pad_w;
  return p;
}

bool applies(const ConvLayer& layer, Index min_channels) {
  const ConvTranspose2dShape& w = layer.window;
  const bool shape =
      !layer.transposed && w.batch == 1 && w.kernel_h == 3 && w.kernel_w == 3 && w.stride_h == 1 && w.stride_w == 1;
  if (!shape) return false;
  switch (conv_algorithm()) {
    case ConvAlgorithm::kDirect:
      return false;
    case ConvAlgorithm::kWinograd:
      return true;
    case ConvAlgorithm::kAuto:
      break;
  }
  // The GEMM does 36 / 144 of the direct multiplications, but each tile's transforms cost work per
  // input and per output channel that the GEMM amortises only over enough channels of the other
  // side.
  return std::min(w.in_channels, w.out_channels) >= min_channels;
}

Plan plan_of(const ConvLayer& layer, const Blocking& blocking) {
  Plan plan;
  plan.in_c = layer.window.in_channels, plan.out_c = layer.window.out_channels;
  plan.in_padded = round_up(plan.in_c, blocking.lanes), plan.out_padded = round_up(plan.out_c, blocking.lanes);
  plan.block = blocking.block;
  // As many GEMM tiles of rows as V and M fit the working set, at least one; more than 8 would
  // only lengthen the last block's imbalance between threads.
  const Index per_group = kPoints * blocking.rows * (plan.in_padded + blocking.block);
  plan.tiles_per_block = std::clamp<Index>(blocking.working_set_floats / per_group, 1, 8) * blocking.rows;
  return plan;
}

void pack(const ConvLayer& layer, const Blocking& blocking, const float* weight, const float* bias, float* packed) {
  const Plan plan = plan_of(layer, blocking);
  std::fill(packed, packed + plan.packed_floats(), 0.0f);
  for (Index co = 0; co < plan.out_c; ++co) {
    const Index b = co / plan.block, lane = co % plan.block, width = plan.block_width(b);
    for (Index ci = 0; ci < plan.in_c; ++ci) {
      const float* g = weight + (co * plan.in_c + ci) * 9;
      // G g G^T in double, rounded once.
      double gg[6][3] = {};
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 3; ++j)
          for (int k = 0; k < 3; ++k) gg[i][j] += kG[i][k] * g[k * 3 + j];
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          double u = 0;
          for (int k = 0; k < 3; ++k) u += gg[i][k] * kG[j][k];
          packed[plan.u_offset(i * 6 + j, b) + ci * width + lane] = static_cast<float>(u);
        }
    }
  }
  if (bias != nullptr) std::copy(bias, bias + plan.out_c, packed + plan.bias_offset());
}

std::size_t workspace_floats(const ConvLayer& layer, const Blocking& blocking, int num_threads) {
  return plan_of(layer, blocking).workspace_floats(num_threads);
}

bool prepare_run(const ConvLayer& layer, const Plan& plan, const float* packed, const ConvTensors& t, float* workspace,
                 std::size_t workspace_floats_given, int num_threads, Args& args) {
  if (!check_run(layer, t, DType::kF32, Layout::kNhwc, "winograd")) return false;
  require(num_threads >= 1, "winograd", [&] { return "num_threads " + std::to_string(num_threads) + " < 1"; });
  require_workspace(workspace, workspace_floats_given, plan.workspace_floats(num_threads), "winograd");
  args.input = static_cast<const float*>(t.input), args.input_stride = t.input_stride;
  args.packed = packed;
  args.residual = static_cast<const float*>(t.residual), args.residual_stride = t.residual_stride;
  args.relu = t.relu;
  args.output = static_cast<float*>(t.output), args.output_stride = t.output_stride;
  args.workspace = workspace;
  return true;
}

}  // namespace lasernet::kernels::detail::winograd
