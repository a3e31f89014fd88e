#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/box.h"
#include "lasernet/detector/detector_config.h"

namespace lasernet::evaluation {

// Which component of a corner's error: along the detection's heading or across it (the box frame
// in which the detector states its corner distributions, detector::Detection::corner_scales).
enum class CornerAxis : std::uint8_t { kAlong = 0, kAcross = 1 };

// One corner coordinate of a matched detection: the truth minus the predicted mean, in the box
// frame, and the predicted Laplace scale of that coordinate; `sweep` groups residuals for the
// bootstrap (the corners of one sweep's objects are not independent draws).
struct CornerResidual {
  std::int64_t sweep = 0;
  CornerAxis axis = CornerAxis::kAlong;
  double error = 0, scale = 0;
  double standard_score() const { return error / scale; }
};

// The eight residuals of a ground-truth box under a detection's corner distributions: `mean` the
// detection's corners, `scales` its along/across scale per corner (x0 y0 .. order: scale 2c along,
// 2c + 1 across). The truth's corners are listed from whichever corner brings them closest to the
// detection's (detector::closest_corner_rotation), since a rectangle's front is ambiguous.
void corner_residuals(const detector::Box& truth, const detector::Corners& mean, const float* scales,
                      std::int64_t sweep, std::vector<CornerResidual>& out);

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

// What a user reads off a set of residuals: the calibration gap, the share of truths inside the
// predicted central 50% and 90% intervals (|z| <= ln 2 and |z| <= ln 10), the sharpness (median
// predicted scale, metres), the mean negative log-likelihood ln(2 b) + |error| / b of the truth
// (nats per coordinate: a proper score, lower when the scales are both calibrated and sharp) and
// how many corner coordinates were scored.
struct CalibrationFigures {
  double gap = 0, coverage_50 = 0, coverage_90 = 0, median_scale = 0, mean_nll = 0;
  std::size_t samples = 0;
};
CalibrationFigures calibration_figures(const std::vector<CornerResidual>& residuals);

// Each figure with a percentile bootstrap 95% interval over sweeps: `resamples` draws of as many
// sweeps as there are, with replacement, each sweep bringing all its residuals. Deterministic for
// a given seed.
struct Interval {
  double low = 0, high = 0;
};
struct CalibrationReport {
  CalibrationFigures figures;
  Interval gap, coverage_50, coverage_90, median_scale, mean_nll;
};
CalibrationReport calibration_report(const std::vector<CornerResidual>& residuals, int resamples = 1000,
                                     std::uint64_t seed = 1);

// The residuals of one axis.
std::vector<CornerResidual> of_axis(const std::vector<CornerResidual>& residuals, CornerAxis axis);

// What a scale map is fitted to minimise: the calibration gap, or the mean negative log-likelihood
// (a proper score, which also rewards scales that tell a good box from a bad one).
enum class FitObjective { kGap, kNll };

// The map b' = sqrt((k b)^2 + c^2) of the residuals' predicted scales that minimises `objective`:
// a grid over k (0.05 to 100, logarithmic) and c (0, and 1 mm to 2 m, logarithmic), then two finer
// grids around the best point. `before` and `after` are the objective with the scales as predicted
// and as mapped.
struct ScaleMapFit {
  detector::ScaleMap map;
  double before = 0, after = 0;
};
ScaleMapFit fit_scale_map(const std::vector<CornerResidual>& residuals, FitObjective objective = FitObjective::kGap);

// The residuals with every scale through `map`.
std::vector<CornerResidual> mapped(std::vector<CornerResidual> residuals, const detector::ScaleMap& map);

}  // namespace lasernet::evaluation
