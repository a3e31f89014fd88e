#include "lasernet/evaluation/calibration.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>

namespace lasernet::evaluation {

void corner_residuals(const detector::Box& truth, const detector::Corners& mean, const float* scales,
                      std::int64_t sweep, std::vector<CornerResidual>& out) {
  const detector::Corners t = detector::box_corners(truth);
  const int shift = detector::closest_corner_rotation(mean, t);
  const detector::Box frame = detector::box_from_corners(mean);
  const double along_x = std::cos(frame.heading), along_y = std::sin(frame.heading);
  for (int c = 0; c < 4; ++c) {
    const int o = (c + shift) % 4;
    const double ex = static_cast<double>(t[2 * o]) - mean[2 * c];
    const double ey = static_cast<double>(t[2 * o + 1]) - mean[2 * c + 1];
    out.push_back({sweep, CornerAxis::kAlong, ex * along_x + ey * along_y, scales[2 * c]});
    out.push_back({sweep, CornerAxis::kAcross, -ex * along_y + ey * along_x, scales[2 * c + 1]});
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
        scores.empty()
            ? 0.0
            : static_cast<double>(std::upper_bound(scores.begin(), scores.end(), z) - scores.begin()) / scores.size();
    c.expected.push_back(p);
    c.observed.push_back(observed);
    c.gap += std::fabs(observed - p);
  }
  c.gap /= levels;
  return c;
}

namespace {

constexpr int kLevels = 99;

// What one sweep contributes to every figure but the median: how many of its standard scores lie
// at or below each level's quantile, and inside the central 50% and 90% intervals.
struct SweepCounts {
  std::array<std::size_t, kLevels> below{};
  std::size_t inside_50 = 0, inside_90 = 0, samples = 0;
  double nll = 0;
  std::vector<double> scales;
};

CalibrationFigures figures_of(const std::vector<const SweepCounts*>& sweeps, std::vector<double>& scales) {
  CalibrationFigures f;
  std::array<std::size_t, kLevels> below{};
  std::size_t inside_50 = 0, inside_90 = 0;
  double nll = 0;
  scales.clear();
  for (const SweepCounts* s : sweeps) {
    for (int i = 0; i < kLevels; ++i) below[static_cast<std::size_t>(i)] += s->below[static_cast<std::size_t>(i)];
    inside_50 += s->inside_50;
    inside_90 += s->inside_90;
    nll += s->nll;
    f.samples += s->samples;
    scales.insert(scales.end(), s->scales.begin(), s->scales.end());
  }
  if (f.samples == 0) return f;
  const double n = static_cast<double>(f.samples);
  for (int i = 0; i < kLevels; ++i)
    f.gap += std::fabs(static_cast<double>(below[static_cast<std::size_t>(i)]) / n -
                       static_cast<double>(i + 1) / (kLevels + 1));
  f.gap /= kLevels;
  f.coverage_50 = static_cast<double>(inside_50) / n;
  f.coverage_90 = static_cast<double>(inside_90) / n;
  f.mean_nll = nll / n;
  const auto middle = scales.begin() + static_cast<std::ptrdiff_t>(scales.size() / 2);
  std::nth_element(scales.begin(), middle, scales.end());
  f.median_scale = *middle;
  return f;
}

std::vector<SweepCounts> counts_by_sweep(const std::vector<CornerResidual>& residuals) {
  std::array<double, kLevels> quantiles{};
  for (int i = 0; i < kLevels; ++i)
    quantiles[static_cast<std::size_t>(i)] = laplace_quantile(static_cast<double>(i + 1) / (kLevels + 1));
  // The central p interval of a standard Laplace is |z| <= -ln(1 - p).
  const double half_50 = std::log(2.0), half_90 = std::log(10.0);
  std::map<std::int64_t, SweepCounts> by_sweep;
  for (const CornerResidual& r : residuals) {
    SweepCounts& s = by_sweep[r.sweep];
    const double z = r.standard_score();
    for (int i = 0; i < kLevels; ++i)
      s.below[static_cast<std::size_t>(i)] += z <= quantiles[static_cast<std::size_t>(i)];
    s.inside_50 += std::fabs(z) <= half_50;
    s.inside_90 += std::fabs(z) <= half_90;
    ++s.samples;
    s.nll += std::log(2.0 * r.scale) + std::fabs(r.error) / r.scale;
    s.scales.push_back(r.scale);
  }
  std::vector<SweepCounts> out;
  out.reserve(by_sweep.size());
  for (auto& entry : by_sweep) out.push_back(std::move(entry.second));
  return out;
}

Interval percentile_interval(std::vector<double> values) {
  if (values.empty()) return {};
  std::sort(values.begin(), values.end());
  const auto at = [&](double q) {
    return values[static_cast<std::size_t>(std::lround(q * static_cast<double>(values.size() - 1)))];
  };
  return {at(0.025), at(0.975)};
}

}  // namespace

CalibrationFigures calibration_figures(const std::vector<CornerResidual>& residuals) {
  const std::vector<SweepCounts> sweeps = counts_by_sweep(residuals);
  std::vector<const SweepCounts*> all;
  for (const SweepCounts& s : sweeps) all.push_back(&s);
  std::vector<double> scales;
  return figures_of(all, scales);
}

CalibrationReport calibration_report(const std::vector<CornerResidual>& residuals, int resamples, std::uint64_t seed) {
  const std::vector<SweepCounts> sweeps = counts_by_sweep(residuals);
  std::vector<const SweepCounts*> drawn;
  for (const SweepCounts& s : sweeps) drawn.push_back(&s);
  std::vector<double> scales;
  CalibrationReport report;
  report.figures = figures_of(drawn, scales);
  if (sweeps.empty()) return report;
  std::mt19937_64 random(seed);
  std::uniform_int_distribution<std::size_t> pick(0, sweeps.size() - 1);
  std::vector<double> gap, coverage_50, coverage_90, median_scale, mean_nll;
  for (int b = 0; b < resamples; ++b) {
    for (auto& d : drawn) d = &sweeps[pick(random)];
    const CalibrationFigures f = figures_of(drawn, scales);
    if (f.samples == 0) continue;
    gap.push_back(f.gap);
    coverage_50.push_back(f.coverage_50);
    coverage_90.push_back(f.coverage_90);
    median_scale.push_back(f.median_scale);
    mean_nll.push_back(f.mean_nll);
  }
  report.gap = percentile_interval(gap);
  report.coverage_50 = percentile_interval(coverage_50);
  report.coverage_90 = percentile_interval(coverage_90);
  report.median_scale = percentile_interval(median_scale);
  report.mean_nll = percentile_interval(mean_nll);
  return report;
}

std::vector<CornerResidual> of_axis(const std::vector<CornerResidual>& residuals, CornerAxis axis) {
  std::vector<CornerResidual> out;
  for (const CornerResidual& r : residuals)
    if (r.axis == axis) out.push_back(r);
  return out;
}

std::vector<CornerResidual> mapped(std::vector<CornerResidual> residuals, const detector::ScaleMap& map) {
  for (CornerResidual& r : residuals) r.scale = map.apply(r.scale);
  return residuals;
}

namespace {

double objective_under(const std::vector<CornerResidual>& residuals, const detector::ScaleMap& map,
                       FitObjective objective, std::vector<double>& z) {
  if (objective == FitObjective::kNll) {
    double nll = 0;
    for (const CornerResidual& r : residuals) {
      const double b = map.apply(r.scale);
      nll += std::log(2.0 * b) + std::fabs(r.error) / b;
    }
    return residuals.empty() ? 0.0 : nll / static_cast<double>(residuals.size());
  }
  z.clear();
  for (const CornerResidual& r : residuals) z.push_back(r.error / map.apply(r.scale));
  return calibration(z).gap;
}

}  // namespace

ScaleMapFit fit_scale_map(const std::vector<CornerResidual>& residuals, FitObjective objective) {
  ScaleMapFit fit;
  std::vector<double> z;
  fit.before = fit.after = objective_under(residuals, fit.map, objective, z);
  if (residuals.empty()) return fit;
  const auto consider = [&](double k, double c) {
    const detector::ScaleMap candidate{k, c};
    const double gap = objective_under(residuals, candidate, objective, z);
    if (gap < fit.after) {
      fit.after = gap;
      fit.map = candidate;
    }
  };
  constexpr int kSteps = 60;
  const double k_low = std::log(0.05), k_high = std::log(100.0), c_low = std::log(1e-3), c_high = std::log(2.0);
  for (int i = 0; i <= kSteps; ++i) {
    const double k = std::exp(k_low + (k_high - k_low) * i / kSteps);
    consider(k, 0.0);
    for (int j = 0; j <= kSteps / 2; ++j) consider(k, std::exp(c_low + (c_high - c_low) * j / (kSteps / 2)));
  }
  // Two finer grids, each a tenth of the step before, around the best point in log k and log c
  // (c = 0 is searched from c_low upwards).
  double k_step = (k_high - k_low) / kSteps, c_step = (c_high - c_low) / (kSteps / 2);
  for (int round = 0; round < 2; ++round) {
    const double k_centre = std::log(fit.map.k);
    const double c_centre = fit.map.c > 0 ? std::log(fit.map.c) : c_low;
    for (int i = -10; i <= 10; ++i)
      for (int j = -10; j <= 10; ++j)
        consider(std::exp(k_centre + k_step * i / 10), std::exp(c_centre + c_step * j / 10));
    k_step /= 10;
    c_step /= 10;
  }
  return fit;
}

}  // namespace lasernet::evaluation
