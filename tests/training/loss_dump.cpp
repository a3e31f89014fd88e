// Test helper for tests/parity/loss_parity_test.py.
//   loss_dump laplace IN.npy OUT.npy   IN [n, 4] = y, y_hat, b, b_hat; OUT [n, 6] = NLL value,
//                                      d/dy_hat, d/db_hat, then the same for the KL divergence
//   loss_dump focal IN.npy OUT.npy G   IN [n, C + 1] = C logits then the target; OUT [n, C + 1] =
//                                      the loss then d/dlogit for each logit, gamma = G
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "lasernet/model_io/npy.h"
#include "lasernet/training/classification_loss.h"
#include "lasernet/training/laplace_loss.h"

int main(int argc, char** argv) {
  if (argc < 4) return 2;
  try {
    const std::string mode = argv[1];
    const auto in = lasernet::model_io::read_npy(argv[2]);
    const std::int64_t n = in.shape.at(0), width = in.shape.at(1);
    std::vector<float> out;
    if (mode == "laplace") {
      for (std::int64_t i = 0; i < n; ++i) {
        const float* r = &in.data[static_cast<std::size_t>(i * width)];
        const auto nll = lasernet::training::laplace_nll(r[0], r[1], r[3]);
        const auto kl = lasernet::training::laplace_kl(r[0], r[1], r[2], r[3]);
        for (double v : {nll.value, nll.d_mean, nll.d_scale, kl.value, kl.d_mean, kl.d_scale})
          out.push_back(static_cast<float>(v));
      }
      lasernet::model_io::write_npy(argv[3], {n, 6}, out.data());
    } else {
      const double gamma = std::atof(argv[4]);
      const std::size_t classes = static_cast<std::size_t>(width - 1);
      std::vector<double> grad(classes);
      for (std::int64_t i = 0; i < n; ++i) {
        const float* r = &in.data[static_cast<std::size_t>(i * width)];
        out.push_back(static_cast<float>(
            lasernet::training::focal_loss(r, classes, static_cast<std::size_t>(r[classes]), gamma, grad.data())));
        for (double g : grad) out.push_back(static_cast<float>(g));
      }
      lasernet::model_io::write_npy(argv[3], {n, width}, out.data());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "loss_dump: %s\n", e.what());
    return 1;
  }
  return 0;
}
