#include "lasernet/training/laplace_loss.h"

#include <cmath>
#include <limits>

namespace lasernet::training {
namespace {

double sign(double v) { return v > 0 ? 1.0 : v < 0 ? -1.0 : 0.0; }

}  // namespace

LaplaceLoss laplace_nll(double y, double y_hat, double b_hat) {
  const double error = std::fabs(y - y_hat);
  LaplaceLoss l;
  l.value = std::log(2.0 * b_hat) + error / b_hat;
  l.d_mean = -sign(y - y_hat) / b_hat;
  l.d_scale = (1.0 - error / b_hat) / b_hat;
  return l;
}

LaplaceLoss laplace_kl(double y, double y_hat, double b, double b_hat) {
  const double error = std::fabs(y - y_hat);
  // exp(-error / b) -> 0 as b -> 0 for any error > 0; at error = 0 it is 1 for every b > 0. With
  // b = 0 the label is a point mass and the term is 0 whatever the error (the NLL's limit).
  const double decay = b > 0 ? std::exp(-error / b) : 0.0;
  const double spread = b * decay + error;  // E_label |y* - y_hat|
  LaplaceLoss l;
  l.value = b > 0 ? std::log(b_hat / b) + spread / b_hat - 1.0 : std::numeric_limits<double>::infinity();
  l.d_mean = -sign(y - y_hat) / b_hat * (1.0 - decay);
  l.d_scale = (1.0 - spread / b_hat) / b_hat;
  return l;
}

}  // namespace lasernet::training
