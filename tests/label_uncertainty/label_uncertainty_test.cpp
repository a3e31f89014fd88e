#include "lasernet/label_uncertainty/label_uncertainty.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace lasernet::label_uncertainty {
namespace {

using ::testing::HasSubstr;

TEST(ConvexHull, KeepsOnlyTheExtremePointsCounterClockwise) {
  std::vector<Point2> points = {{0, 0}, {2, 0}, {2, 1}, {0, 1}, {1, 0.5}, {0.5, 0.2}, {1, 0}, {2, 0}};
  const auto hull = convex_hull(points);
  ASSERT_EQ(hull.size(), 4u);  // collinear (1, 0) and the duplicate dropped
  EXPECT_NEAR(polygon_area(hull), 2.0, 1e-12);
  EXPECT_TRUE(convex_hull({{1, 1}, {2, 2}}).size() < 3);
}

TEST(HullIou, HalfCoveredLabelByHand) {
  // A 4 x 2 label; points only in its front half (x in [0, 2]): hull area 4, union 8, IoU 1/2.
  const detector::Box label{0, 0, 0, 4, 2};
  TrackObservation o{label, {{0, -1}, {2, -1}, {2, 1}, {0, 1}, {1, 0}, {1.5, 0.3}}};
  EXPECT_NEAR(hull_iou({o}, 0), 0.5, 1e-12);
  // Points spilling out of the label count in the union: the hull [-3, 0] x [-1, 1] (area 6) meets
  // the label in [-2, 0] x [-1, 1] (area 4); union 6 + 8 - 4 = 10, IoU 0.4.
  o.points = {{-3, -1}, {0, -1}, {0, 1}, {-3, 1}};
  EXPECT_NEAR(hull_iou({o}, 0), 0.4, 1e-12);
  EXPECT_EQ(hull_iou({{label, {{0, 0}, {1, 1}}}}, 0), 0.0);
}

TEST(HullIou, PointsFromEverySweepOfAMovingTrackAggregateRigidly) {
  // The object's points in its own frame, seen in five sweeps while it drives and turns; each
  // sweep sees a different part. Aggregated into any reference, they must give the IoU of all of
  // them seen at once in that label.
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> along(-2.2, 2.2), across(-0.9, 0.9);
  const detector::Box reference_label{10, 5, 0.3f, 4.4f, 1.8f};
  std::vector<TrackObservation> track;
  std::vector<Point2> all_local;
  for (int sweep = 0; sweep < 5; ++sweep) {
    const detector::Box label{10.0f + 1.5f * sweep, 5.0f + 0.4f * sweep, 0.3f + 0.1f * sweep, 4.4f, 1.8f};
    TrackObservation o{label, {}};
    for (int i = 0; i < 30; ++i) {
      // Each sweep sees one side: its points stay on one half of the object.
      Point2 local{along(rng) * (sweep % 2 ? 0.5 : 1.0), std::fabs(across(rng)) * (sweep < 3 ? 1 : -1)};
      all_local.push_back(local);
      const double c = std::cos(label.heading), s = std::sin(label.heading);
      o.points.push_back({label.center_x + c * local.x - s * local.y, label.center_y + s * local.x + c * local.y});
    }
    track.push_back(o);
  }
  track[2].label = reference_label;
  // Re-place sweep 2's points for its new label pose.
  for (int i = 0; i < 30; ++i) {
    const Point2 local = all_local[2 * 30 + i];
    const double c = std::cos(reference_label.heading), s = std::sin(reference_label.heading);
    track[2].points[i] = {reference_label.center_x + c * local.x - s * local.y,
                          reference_label.center_y + s * local.x + c * local.y};
  }
  TrackObservation at_once{reference_label, {}};
  for (const Point2& local : all_local) {
    const double c = std::cos(reference_label.heading), s = std::sin(reference_label.heading);
    at_once.points.push_back(
        {reference_label.center_x + c * local.x - s * local.y, reference_label.center_y + s * local.x + c * local.y});
  }
  const double expected = hull_iou({at_once}, 0);
  EXPECT_GT(expected, 0.5);
  EXPECT_NEAR(hull_iou(track, 2), expected, 1e-6);
  // A single sweep sees less of the object than the whole track.
  EXPECT_LT(hull_iou({track[2]}, 0), expected);
}

TEST(ScaleMapping, SolvesThePapersAnchors) {
  for (const auto& anchors :
       std::vector<std::array<double, 3>>{{2.0, 0.05, 0.01}, {1.0, 0.05, 0.01}, {0.5, 0.05, 0.01}, {0.1, 0.05, 0.01}}) {
    const ScaleMapping m = scale_mapping_from_anchors(anchors[0], anchors[1], anchors[2]);
    EXPECT_NEAR(m(0.0), anchors[0], 1e-12);
    EXPECT_NEAR(m(0.5), anchors[1], 1e-12);
    EXPECT_NEAR(m(1.0), anchors[2], 1e-12);
    EXPECT_GT(m.beta, 0.0);
  }
  // By hand for 2.00 -> 0.05 -> 0.01: u = 0.04 / 1.95, beta = -2 ln u = 7.775, alpha = 1.95 / (1 - u).
  const ScaleMapping m = scale_mapping_from_anchors(2.0, 0.05, 0.01);
  EXPECT_NEAR(m.beta, -2 * std::log(0.04 / 1.95), 1e-12);
  EXPECT_NEAR(m.alpha, 1.95 / (1 - 0.04 / 1.95), 1e-12);
  EXPECT_EQ(scale_mapping_from_anchors(0.1, 0.1, 0.1)(0.7), 0.1);
}

TEST(ScaleMapping, ImpossibleAnchorsAreRefusedWithTheReason) {
  auto error_of = [](double a, double b, double c) {
    try {
      scale_mapping_from_anchors(a, b, c);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(error_of(0.05, 1.0, 0.01), HasSubstr("the scales must fall"));
  EXPECT_THAT(error_of(1.0, 0.6, 0.01), HasSubstr("it needs b(0) - b(0.5) > b(0.5) - b(1)"));
  EXPECT_THAT(error_of(1.0, 0.5, 0.0), HasSubstr("must be positive"));
}

}  // namespace
}  // namespace lasernet::label_uncertainty
