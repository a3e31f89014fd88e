#include "lasernet/evaluation/calibration.h"

#include <algorithm>
#include <cmath>

namespace lasernet::evaluation {

void corner_standard_scores(const detector::Box& truth, const detector::Corners& mean, const float* scales,
                            std::vector<double>& scores) {
  const detector::Corners t = detector::box_corners(truth);
  const int shift = detector::closest_corner_rotation(mean, t);
  for (int c = 0; c < 4; ++c) {
    const int o = (c + shift) % 4;
    scores.push_back((static_cast<double>(t[2 * o]) - mean[2 * c]) / scales[2 * c]);
    scores.push_back((static_cast<double>(t[2 * o + 1]) - mean[2 * c + 1]) / scales[2 * c + 1]);
  }
}

double laplace_cdf(double z) { return z < 0 ? 0.5 * std::exp(z) : 1.0 - 0.5 * std::exp(-z); }

double laplace_quantile(double p) { return p < 0.5 ? std::log(2.0 * p) : -std::log(2.0 * (1.0 - p)); }

Calibration calibration(std::vector<double> scores, int levels) {
  Calibration c;
  c.samples = scores.size();
  std::sort(scores.begin(), scores.end());
  for (int i = 1; i <= levels; ++i) {
    const double p = static_cast<double>(i) / (levels + 1);
    const double z = laplace_quantile(p);
    const double observed =
        scores.empty() ? 0.0
                       : static_cast<double>(std::upper_bound(scores.begin(), scores.end(), z) - scores.begin()) / scores.size();
    c.expected.push_back(p);
    c.observed.push_back(observed);
    c.gap += std::fabs(observed - p);
  }
  c.gap /= levels;
  return c;
}

}  // namespace lasernet::evaluation
