#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "lasernet/evaluation/average_precision.h"
#include "lasernet/evaluation/calibration.h"
#include "lasernet/evaluation/svg_plot.h"

namespace lasernet::evaluation {
namespace {

ScoredBox box(std::int64_t frame, float x, float y, float score = 1.0f, std::int32_t cls = 0, float heading = 0) {
  ScoredBox b;
  b.frame = frame;
  b.cls = cls;
  b.score = score;
  b.box = {x, y, heading, 4.0f, 2.0f};
  return b;
}

const EvaluationRegion kRegion;

TEST(AveragePrecision, KnownAnswers) {
  const std::vector<ScoredBox> truth = {box(0, 10, 0), box(0, 20, 3), box(1, 15, -2)};
  // Perfect: every truth found, nothing else.
  EXPECT_DOUBLE_EQ(average_precision(truth, truth, 0, 0.7, kRegion).average_precision, 1.0);
  // All missed.
  EXPECT_DOUBLE_EQ(average_precision({box(0, 40, 10)}, truth, 0, 0.7, kRegion).average_precision, 0.0);
  EXPECT_DOUBLE_EQ(average_precision({}, truth, 0, 0.7, kRegion).average_precision, 0.0);
  // Duplicates after the truth is found are false positives but do not lower the interpolated AP.
  std::vector<ScoredBox> dup = truth;
  for (ScoredBox b : truth) {
    b.score = 0.5f;
    dup.push_back(b);
  }
  const PrecisionRecall d = average_precision(dup, truth, 0, 0.7, kRegion);
  EXPECT_EQ(d.true_positives, 3u);
  EXPECT_EQ(d.false_positives, 3u);
  EXPECT_DOUBLE_EQ(d.average_precision, 1.0);
  // Half right, by hand: 2 truths; the best-scored detection finds one, the next is wrong: recall
  // reaches 1/2 at precision 1, so 20 of the 40 recall points score 1: AP 0.5.
  const std::vector<ScoredBox> two = {box(0, 10, 0), box(0, 30, 0)};
  EXPECT_DOUBLE_EQ(
      average_precision({box(0, 10, 0, 0.9f), box(0, 50, 20, 0.8f)}, two, 0, 0.7, kRegion).average_precision, 0.5);
  // The wrong one first: recall 1/2 at precision 1/2: AP 0.25.
  EXPECT_DOUBLE_EQ(
      average_precision({box(0, 10, 0, 0.7f), box(0, 50, 20, 0.8f)}, two, 0, 0.7, kRegion).average_precision, 0.25);
  // A box shifted by 0.5 m along its length has IoU 3.5 / 4.5 = 0.78: a match at 0.7, not at 0.8.
  EXPECT_DOUBLE_EQ(average_precision({box(0, 10.5f, 0)}, {box(0, 10, 0)}, 0, 0.7, kRegion).average_precision, 1.0);
  EXPECT_DOUBLE_EQ(average_precision({box(0, 10.5f, 0)}, {box(0, 10, 0)}, 0, 0.8, kRegion).average_precision, 0.0);
  // Other frames, classes and boxes outside the region do not count.
  EXPECT_DOUBLE_EQ(average_precision({box(1, 10, 0)}, {box(0, 10, 0)}, 0, 0.7, kRegion).average_precision, 0.0);
  EXPECT_EQ(average_precision({box(0, 10, 0, 1, 1)}, {box(0, 10, 0), box(0, 80, 0), box(0, -10, 0)}, 0, 0.7, kRegion)
                .ground_truths,
            1u);
  // A tie is one score threshold: with the wrong one and the right one at the same score, the only
  // point on the curve is recall 1/2 at precision 1/2 (AP 0.25), in either listing order; per
  // detection, listing the right one first would have scored 0.5.
  EXPECT_DOUBLE_EQ(
      average_precision({box(0, 10, 0, 0.8f), box(0, 50, 20, 0.8f)}, two, 0, 0.7, kRegion).average_precision, 0.25);
  EXPECT_DOUBLE_EQ(
      average_precision({box(0, 50, 20, 0.8f), box(0, 10, 0, 0.8f)}, two, 0, 0.7, kRegion).average_precision, 0.25);
  // VOC's 11-point rule on the half-right case: recalls 0, 0.1 .. 0.5 score 1 of 11 points.
  EXPECT_NEAR(
      average_precision({box(0, 10, 0, 0.9f), box(0, 50, 20, 0.8f)}, two, 0, 0.7, kRegion, 11, true).average_precision,
      6.0 / 11.0, 1e-12);
}

// KITTI's AOS by hand: a 4 x 2 box turned by pi is the same rectangle (IoU 1) facing the other
// way, orientation similarity (1 + cos pi) / 2 = 0. Sums of a few exact terms: equality to 1e-12.
TEST(AverageOrientationSimilarity, KnownAnswers) {
  const std::vector<ScoredBox> truth = {box(0, 10, 0), box(0, 30, 5)};
  const PrecisionRecall right = average_precision(truth, truth, 0, 0.7, kRegion);
  EXPECT_NEAR(right.average_orientation_similarity, 1.0, 1e-12);
  const float pi = 3.14159265f;
  const PrecisionRecall turned =
      average_precision({box(0, 10, 0, 0.9f, 0, pi), box(0, 30, 5, 0.8f, 0, -pi)}, truth, 0, 0.7, kRegion);
  EXPECT_DOUBLE_EQ(turned.average_precision, 1.0);
  EXPECT_NEAR(turned.average_orientation_similarity, 0.0, 1e-12);
  // The first detection right, the second turned: similarity 1 up to recall 0.5, then 1/2 (half of
  // the two matched); interpolated over 40 recall points, (20 x 1 + 20 x 0.5) / 40 = 0.75.
  const PrecisionRecall half =
      average_precision({box(0, 10, 0, 0.9f), box(0, 30, 5, 0.8f, 0, pi)}, truth, 0, 0.7, kRegion);
  EXPECT_DOUBLE_EQ(half.average_precision, 1.0);
  EXPECT_NEAR(half.average_orientation_similarity, 0.75, 1e-6);
  ASSERT_EQ(half.heading_errors.size(), 2u);
  EXPECT_NEAR(half.heading_errors[0], 0.0, 1e-12);
  EXPECT_NEAR(half.heading_errors[1], 3.14159265358979, 1e-6);
  // A false positive adds no similarity but counts in the denominator: AOS <= AP always.
  const PrecisionRecall with_false =
      average_precision({box(0, 10, 0, 0.9f), box(0, 50, -5, 0.85f), box(0, 30, 5, 0.8f)}, truth, 0, 0.7, kRegion);
  EXPECT_NEAR(with_false.average_orientation_similarity, with_false.average_precision, 1e-12);
  // Headings either side of +-pi are close: 3.1 against -3.1 is 0.083 rad, not 6.2.
  const PrecisionRecall wrapped =
      average_precision({box(0, 10, 0, 0.9f, 0, 3.1f)}, {box(0, 10, 0, 1, 0, -3.1f)}, 0, 0.5, kRegion);
  ASSERT_EQ(wrapped.heading_errors.size(), 1u);
  EXPECT_NEAR(wrapped.heading_errors[0], 2 * 3.14159265358979 - 6.2, 1e-6);
}

TEST(HeadingAccuracy, ShareFacingTheRightWayAndMedian) {
  const HeadingAccuracy even = heading_accuracy({0.1, 3.0, 1.0, 2.0});
  EXPECT_EQ(even.matched, 4u);
  EXPECT_DOUBLE_EQ(even.right_share, 0.5);  // 0.1 and 1.0 are within pi / 2
  EXPECT_NEAR(even.median_error_deg, 1.5 * 180 / 3.14159265358979, 1e-9);
  const HeadingAccuracy odd = heading_accuracy({0.2, 3.1, 0.4});
  EXPECT_NEAR(odd.right_share, 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(odd.median_error_deg, 0.4 * 180 / 3.14159265358979, 1e-9);
  const HeadingAccuracy none = heading_accuracy({});
  EXPECT_EQ(none.matched, 0u);
  EXPECT_EQ(none.right_share, 0.0);
}

TEST(RotatedIou, AgreesWithAnIndependentGridCount) {
  // The polygon clipper against counting cells of a fine grid inside both rectangles.
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> pos(-1.5f, 1.5f), angle(-3.1f, 3.1f), size(0.5f, 4.0f);
  for (int trial = 0; trial < 20; ++trial) {
    const detector::Box a{pos(rng), pos(rng), angle(rng), size(rng), size(rng)};
    const detector::Box b{pos(rng), pos(rng), angle(rng), size(rng), size(rng)};
    auto in = [](const detector::Box& r, double x, double y) {
      const double c = std::cos(r.heading), s = std::sin(r.heading), dx = x - r.center_x, dy = y - r.center_y;
      return std::fabs(c * dx + s * dy) <= r.length / 2 && std::fabs(-s * dx + c * dy) <= r.width / 2;
    };
    const double step = 0.01;
    double inter = 0, uni = 0;
    for (double x = -5; x < 5; x += step)
      for (double y = -5; y < 5; y += step) {
        const bool ia = in(a, x, y), ib = in(b, x, y);
        inter += ia && ib;
        uni += ia || ib;
      }
    // The grid's error is about the perimeter times the cell size over the area: below 0.01 here.
    EXPECT_NEAR(detector::box_iou(detector::box_corners(a), detector::box_corners(b)), inter / uni, 0.01) << trial;
  }
}

TEST(Calibration, LaplaceSamplesAreCalibratedAndMisScaledOnesAreNot) {
  std::mt19937 rng(8);
  std::exponential_distribution<double> exponential(1.0);
  std::bernoulli_distribution coin(0.5);
  std::vector<double> right, overconfident, underconfident;
  for (int i = 0; i < 20000; ++i) {
    const double z = (coin(rng) ? 1 : -1) * exponential(rng);  // standard Laplace
    right.push_back(z);
    overconfident.push_back(3.0 * z);  // predicted scale a third of the true one
    underconfident.push_back(z / 3.0);
  }
  // 20000 samples: the empirical CDF is within ~1/sqrt(20000) = 0.007 of the true one.
  EXPECT_LT(calibration(right).gap, 0.01);
  EXPECT_GT(calibration(overconfident).gap, 0.1);
  EXPECT_GT(calibration(underconfident).gap, 0.1);
  EXPECT_NEAR(laplace_cdf(laplace_quantile(0.3)), 0.3, 1e-12);
  EXPECT_NEAR(laplace_cdf(0), 0.5, 1e-15);
}

// The standard scores of the truth's corner residuals under the detection's scales, along and
// across alternating.
std::vector<double> corner_standard_scores(const detector::Box& truth, const detector::Corners& mean,
                                           const float* scales) {
  std::vector<CornerResidual> residuals;
  corner_residuals(truth, mean, scales, 0, residuals);
  std::vector<double> scores;
  for (const CornerResidual& r : residuals) scores.push_back(r.standard_score());
  return scores;
}

TEST(Calibration, CornerScoresUseTheCloserCornerOrder) {
  const detector::Box truth{10, 0, 0, 4, 2};
  detector::Corners mean = detector::box_corners({10.2f, 0, static_cast<float>(M_PI), 4, 2});  // turned round
  const float scales[8] = {0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f};
  const std::vector<double> scores = corner_standard_scores(truth, mean, scales);
  ASSERT_EQ(scores.size(), 8u);
  // Truth corners are 0.2 m behind the mean along x, which is 0.2 m ahead along the detection's
  // heading (it faces -x): each along score +2, each across score 0.
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(scores[2 * c], 2.0, 1e-4);
    EXPECT_NEAR(scores[2 * c + 1], 0.0, 1e-4);
  }
}

TEST(Calibration, CornerScoresPairCornersOfAQuarterTurnedListing) {
  // The detection lists the truth's 4 x 2 rectangle as 2 x 4 turned by 90 deg, 0.2 m further
  // along y, which is its heading: once paired corner to corner, each along score is -2 and each
  // across score 0.
  const detector::Box truth{10, 0, 0, 4, 2};
  const detector::Corners mean = detector::box_corners({10, 0.2f, static_cast<float>(M_PI / 2), 2, 4});
  const float scales[8] = {0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f};
  const std::vector<double> scores = corner_standard_scores(truth, mean, scales);
  ASSERT_EQ(scores.size(), 8u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(scores[2 * c], -2.0, 1e-4);
    EXPECT_NEAR(scores[2 * c + 1], 0.0, 1e-4);
  }
}

TEST(Calibration, ResidualsAreInTheBoxFrameWithTheirOwnAxisScale) {
  // A detection heading 30 deg, the truth shifted 0.3 m along that heading and 0.1 m across it.
  const float h = static_cast<float>(M_PI / 6);
  const detector::Box detected{20, 5, h, 4, 2};
  const detector::Box truth{20 + 0.3f * std::cos(h) - 0.1f * std::sin(h), 5 + 0.3f * std::sin(h) + 0.1f * std::cos(h),
                            h, 4, 2};
  const float scales[8] = {0.1f, 0.05f, 0.1f, 0.05f, 0.1f, 0.05f, 0.1f, 0.05f};
  std::vector<CornerResidual> residuals;
  corner_residuals(truth, detector::box_corners(detected), scales, 7, residuals);
  ASSERT_EQ(residuals.size(), 8u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_EQ(residuals[2 * c].axis, CornerAxis::kAlong);
    EXPECT_EQ(residuals[2 * c + 1].axis, CornerAxis::kAcross);
    EXPECT_EQ(residuals[2 * c].sweep, 7);
    // float corners of a box 20 m out: about 2e-6 m of rounding.
    EXPECT_NEAR(residuals[2 * c].error, 0.3, 1e-5);
    EXPECT_NEAR(residuals[2 * c + 1].error, 0.1, 1e-5);
    EXPECT_NEAR(residuals[2 * c].standard_score(), 3.0, 1e-4);
    EXPECT_NEAR(residuals[2 * c + 1].standard_score(), 2.0, 1e-4);
  }
}

// Residuals of 200 sweeps of 40 corner coordinates, Laplace errors of scale `truth_scale` that are
// predicted with scale `predicted_scale`.
std::vector<CornerResidual> laplace_residuals(double truth_scale, double predicted_scale, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::exponential_distribution<double> exponential(1.0);
  std::bernoulli_distribution coin(0.5);
  std::vector<CornerResidual> out;
  for (int sweep = 0; sweep < 200; ++sweep)
    for (int i = 0; i < 40; ++i)
      out.push_back({sweep, i % 2 ? CornerAxis::kAcross : CornerAxis::kAlong,
                     truth_scale * (coin(rng) ? 1 : -1) * exponential(rng), predicted_scale});
  return out;
}

TEST(Calibration, FiguresAndBootstrapIntervalsOfKnownDistributions) {
  const std::vector<CornerResidual> right = laplace_residuals(0.1, 0.1, 3);
  const CalibrationReport r = calibration_report(right, 400);
  // 8000 samples: a binomial share near 0.5 has a standard error of 0.0056, so 0.02 is > 3 of them.
  EXPECT_EQ(r.figures.samples, 8000u);
  EXPECT_NEAR(r.figures.coverage_50, 0.5, 0.02);
  EXPECT_NEAR(r.figures.coverage_90, 0.9, 0.012);  // standard error 0.0034
  EXPECT_LT(r.figures.gap, 0.015);
  EXPECT_DOUBLE_EQ(r.figures.median_scale, 0.1);
  // A Laplace's expected NLL under its own scale b is ln(2 b) + 1; the sample mean of 8000 |z|
  // (variance 1) is within 4 / sqrt(8000) = 0.045 of 1.
  EXPECT_NEAR(r.figures.mean_nll, std::log(0.2) + 1, 0.045);
  // The interval holds its own estimate, and its width is about 4 standard errors.
  EXPECT_LE(r.coverage_90.low, r.figures.coverage_90);
  EXPECT_GE(r.coverage_90.high, r.figures.coverage_90);
  EXPECT_GT(r.coverage_90.high - r.coverage_90.low, 2 * 0.0034);
  EXPECT_LT(r.coverage_90.high - r.coverage_90.low, 8 * 0.0034);
  // The same errors predicted three times too sharp: the central 90% interval |z| <= ln 10 holds
  // an error of scale 3 with probability 1 - 10^(-1/3) = 0.536, far outside the interval.
  const CalibrationReport sharp = calibration_report(laplace_residuals(0.3, 0.1, 3), 400);
  EXPECT_NEAR(sharp.figures.coverage_90, 1 - std::pow(10.0, -1.0 / 3), 0.02);
  EXPECT_GT(sharp.gap.low, 0.1);
  EXPECT_LT(sharp.coverage_90.high, 0.6);
  // Over-confident is worse in NLL: ln(0.2) + 3 against ln(0.6) + 1 for the right scale.
  EXPECT_NEAR(sharp.figures.mean_nll, std::log(0.2) + 3, 0.15);
  // Deterministic for a seed; another seed draws other resamples.
  const CalibrationReport again = calibration_report(right, 400);
  EXPECT_EQ(again.gap.low, r.gap.low);
  EXPECT_EQ(again.coverage_50.high, r.coverage_50.high);
  EXPECT_EQ(of_axis(right, CornerAxis::kAcross).size(), 4000u);
}

TEST(SvgPlot, WritesWellFormedFiles) {
  const std::string dir = ::testing::TempDir();
  write_line_plot(dir + "/line.svg", "calibration", "expected", "observed", {{"a <b>", {0, 1}, {0, 1}, false}}, 0, 1, 0,
                  1);
  write_histogram(dir + "/hist.svg", "IoU", "IoU", {0.1, 0.5, 0.55, 0.9}, 10, 0, 1);
  write_bev(dir + "/bev.svg", "sweep", {{{10, 1}}}, {{detector::box_corners({10, 0, 0, 4, 2}), {}, true, "car"}}, 40);
  for (const char* name : {"/line.svg", "/hist.svg", "/bev.svg"}) {
    std::ifstream in(dir + name);
    std::stringstream text;
    text << in.rdbuf();
    EXPECT_EQ(text.str().rfind("<svg", 0), 0u) << name;
    EXPECT_NE(text.str().find("</svg>"), std::string::npos) << name;
  }
  std::ifstream in(dir + "/line.svg");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("a &lt;b&gt;"), std::string::npos);
}

}  // namespace
}  // namespace lasernet::evaluation
