// The Winograd F(4x4, 3x3) twin (reference.h): the algorithm of winograd_f4x3.h in double, tile by
// tile, and the error bound of an fp32 implementation of it.

#include <cmath>
#include <vector>

#include "lasernet/kernels/reference.h"
#include "winograd/winograd_f4x3.h"

namespace lasernet::kernels::reference {
namespace {

using detail::winograd::Index;
using detail::winograd::kAt;
using detail::winograd::kBt;
using detail::winograd::kG;

// The pipeline of one output tile and channel: Y = A^T [sum over ci of U_ci . V_ci] A, with the
// matrices' entries replaced by their absolute values where `magnitudes` (the bound's computation).
void tile_output(const ConvLayer& layer, const float* weight, const ConvTensors& t, Index ty, Index tx, Index co,
                 bool magnitudes, double (&y)[4][4]) {
  const ConvTranspose2dShape& w = layer.window;
  const auto value = [magnitudes](double x) { return magnitudes ? std::fabs(x) : x; };
  const float* input = static_cast<const float*>(t.input);
  double m[6][6] = {};
  for (Index ci = 0; ci < w.in_channels; ++ci) {
    double d[6][6];
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {
        const Index y_in = ty * 4 - w.pad_h + i, x_in = tx * 4 - w.pad_w + j;
        const bool inside = y_in >= 0 && y_in < w.in_h && x_in >= 0 && x_in < w.in_w;
        d[i][j] = inside ? value(input[(y_in * w.in_w + x_in) * t.input_stride + ci]) : 0.0;
      }
    double bd[6][6] = {}, v[6][6] = {}, gg[6][3] = {}, u[6][6] = {};
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 6; ++k) bd[i][j] += value(kBt[i][k]) * d[k][j];
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 6; ++k) v[i][j] += bd[i][k] * value(kBt[j][k]);
    const float* g = weight + (co * w.in_channels + ci) * 9;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) gg[i][j] += value(kG[i][k]) * value(g[k * 3 + j]);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 3; ++k) u[i][j] += gg[i][k] * value(kG[j][k]);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) m[i][j] += u[i][j] * v[i][j];
  }
  double am[4][6] = {};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 6; ++j)
      for (int k = 0; k < 6; ++k) am[i][j] += value(kAt[i][k]) * m[k][j];
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      y[i][j] = 0;
      for (int k = 0; k < 6; ++k) y[i][j] += am[i][k] * value(kAt[j][k]);
    }
}

template <typename Store>
void for_each_output(const ConvLayer& layer, const float* weight, const float* bias, const ConvTensors& t,
                     bool magnitudes, Store&& store) {
  layer.validate();
  const ConvTranspose2dShape& w = layer.window;
  const Index oh = layer.out_h(), ow = layer.out_w();
  const float* residual = static_cast<const float*>(t.residual);
  for (Index ty = 0; ty * 4 < oh; ++ty)
    for (Index tx = 0; tx * 4 < ow; ++tx)
      for (Index co = 0; co < w.out_channels; ++co) {
        double y[4][4];
        tile_output(layer, weight, t, ty, tx, co, magnitudes, y);
        for (Index i = 0; i < 4 && ty * 4 + i < oh; ++i)
          for (Index j = 0; j < 4 && tx * 4 + j < ow; ++j) {
            const Index pixel = (ty * 4 + i) * ow + tx * 4 + j;
            double sum = y[i][j];
            if (bias != nullptr) sum += magnitudes ? std::fabs(bias[co]) : bias[co];
            if (residual != nullptr) {
              const double r = residual[pixel * t.residual_stride + co];
              sum += magnitudes ? std::fabs(r) : r;
            }
            store(pixel * t.output_stride + co, sum);
          }
      }
}

}  // namespace

void conv_winograd_f4x3(const ConvLayer& layer, const float* weight, const float* bias, const ConvTensors& t) {
  float* output = static_cast<float*>(t.output);
  for_each_output(layer, weight, bias, t, false, [&](Index at, double sum) {
    if (t.relu && sum < 0.0) sum = 0.0;
    output[at] = static_cast<float>(sum);
  });
}

void winograd_f4x3_error_bound(const ConvLayer& layer, const float* weight, const float* bias, const ConvTensors& t,
                               double* bound) {
  const double n = static_cast<double>(layer.window.in_channels + detail::winograd::kPathRoundings);
  const double u = std::ldexp(1.0, -24);
  const double gamma = n * u / (1.0 - n * u);
  // ReLU only lowers an error (it clamps both sides to the same 0), so the bound holds past it.
  for_each_output(layer, weight, bias, t, true, [&](Index at, double magnitude) { bound[at] = gamma * magnitude; });
}

}  // namespace lasernet::kernels::reference
