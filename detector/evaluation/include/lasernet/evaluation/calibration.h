#pragma once

#include <vector>

#include "lasernet/detector/box.h"

namespace lasernet::evaluation {

// Standard scores (y - y_hat) / b_hat of the eight corner coordinates of a ground-truth box under a
// detection's Laplace distributions. The truth's corners are listed from whichever corner brings
// them closest to the detection's (detector::closest_corner_rotation), since a rectangle's front is
// ambiguous.
void corner_standard_scores(const detector::Box& truth, const detector::Corners& mean, const float* scales,
                            std::vector<double>& scores);

// Standard Laplace CDF and quantile.
double laplace_cdf(double z);
double laplace_quantile(double p);

// How well standard scores follow a standard Laplace: at each expected probability p in `levels`
// (0.01 .. 0.99 by default), the observed fraction of scores at or below the p-quantile; `gap` is
// the mean |observed - p| (0 for perfect calibration; over-confident predictions push it up).
struct Calibration {
  std::vector<double> expected, observed;
  double gap = 0;
  std::size_t samples = 0;
};
Calibration calibration(std::vector<double> scores, int levels = 99);

}  // namespace lasernet::evaluation
