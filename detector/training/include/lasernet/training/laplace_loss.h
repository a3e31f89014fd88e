#pragma once

namespace lasernet::training {

// A loss value with its partial derivatives with respect to the predicted mean y_hat and the
// predicted scale b_hat (networks predict s = log b_hat; d/ds = b_hat * d/db_hat).
struct LaplaceLoss {
  double value = 0;
  double d_mean = 0;
  double d_scale = 0;
};

// Negative log likelihood of a Laplace distribution (paper eq. 4):
//   L = log(2 b_hat) + |y - y_hat| / b_hat,
//   dL/dy_hat = -sgn(y - y_hat) / b_hat,   dL/db_hat = (1 - |y - y_hat| / b_hat) / b_hat.
// b_hat must be positive.
LaplaceLoss laplace_nll(double y, double y_hat, double b_hat);

// KL divergence from the label's Laplace(y, b) to the prediction's Laplace(y_hat, b_hat) (eq. 11):
//   L = log(b_hat / b) + (b exp(-|y - y_hat| / b) + |y - y_hat|) / b_hat - 1,
// with the derivatives of eqs. 12-13. Stable for tiny b (the exponential underflows to 0 cleanly)
// and for large errors. b = 0 is allowed: the divergence itself is then infinite (value is
// +inf) but the derivatives are exactly the NLL's, as the paper notes.
LaplaceLoss laplace_kl(double y, double y_hat, double b, double b_hat);

}  // namespace lasernet::training
