#include "lasernet/detector/motion_direction.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

Detection detection(double x, double y, double heading, std::int32_t cls = 0) {
  Detection d;
  d.cls = cls;
  d.box = {static_cast<float>(x), static_cast<float>(y), static_cast<float>(heading), 4.0f, 2.0f};
  d.corners = box_corners(d.box);
  d.corner_scales.fill(0.1f);
  d.covariance = box_covariance(d.corners, d.corner_scales);
  return d;
}

double heading_error(double a, double b) { return std::fabs(std::remainder(a - b, 2 * M_PI)); }

// A box moving along +x at 5 m/s, its heading regressed the wrong way round (pi): once its
// displacement is significant, every detection of it faces +x, listed front-left first.
TEST(MotionDirection, AMovingBoxFacesTheWayItMoves) {
  MotionDirection motion;
  int first_turned = -1;
  for (int k = 0; k < 10; ++k) {
    std::vector<Detection> sweep = {detection(20 + 0.5 * k, 3, M_PI)};
    const std::size_t turned = motion.apply(sweep, {}, 0.1 * k);
    if (turned > 0 && first_turned < 0) first_turned = k;
    if (first_turned >= 0) {
      EXPECT_EQ(turned, 1u) << k;
      EXPECT_LT(heading_error(sweep[0].box.heading, 0.0), 1e-5) << k;
      const Corners expected = box_corners({static_cast<float>(20 + 0.5 * k), 3, 0, 4, 2});
      for (int i = 0; i < 8; ++i) EXPECT_NEAR(sweep[0].corners[i], expected[i], 1e-4f) << k << " " << i;
    }
  }
  // The centre's deviation per axis: the corners' (0.1 m scales: sqrt(4 x 2 x 0.1^2 / 16) = 0.071 m)
  // and the box jump allowance (0.05 x 4 m = 0.2 m) together 0.212 m, so a displacement's is 0.3 m:
  // 0.5 m after one sweep is 1.7 of them, 1.0 m after two is 3.3, above the significance of 3.
  EXPECT_EQ(first_turned, 2);
  EXPECT_EQ(motion.tracks(), 1u);
}

TEST(MotionDirection, ABoxMovingBackwardsOfItsHeadingIsTurned) {
  MotionDirection motion;
  std::size_t turned = 0;
  for (int k = 0; k < 5; ++k) {
    std::vector<Detection> sweep = {detection(30 - 0.8 * k, -2, 0.0)};
    turned += motion.apply(sweep, {}, 0.1 * k);
    if (k > 1) {
      EXPECT_LT(heading_error(sweep[0].box.heading, M_PI), 1e-5) << k;
    }
  }
  // 0.8 m after one sweep is 2.7 deviations of the displacement (0.3 m, as above), 1.6 m after two
  // is 5.3: turned from the third sweep on.
  EXPECT_EQ(turned, 3u);
}

// A standing box whose centre wobbles by a few centimetres (well inside its covariance), seen from
// a sensor that drives past it: its world position does not move, so it never gets a direction.
TEST(MotionDirection, AStandingBoxSeenFromAMovingSensorKeepsItsHeading) {
  MotionDirection motion;
  std::mt19937 rng(3);
  std::normal_distribution<double> wobble(0.0, 0.03);
  for (int k = 0; k < 20; ++k) {
    const SensorPose sensor{1.0 * k, 0.0, 0.01 * k};
    // The box at world (25, 4) facing world pi / 2, in the sensor's frame.
    const double c = std::cos(sensor.yaw), s = std::sin(sensor.yaw);
    const double wx = 25 + wobble(rng) - sensor.x, wy = 4 + wobble(rng) - sensor.y;
    std::vector<Detection> sweep = {detection(c * wx + s * wy, -s * wx + c * wy, M_PI / 2 - sensor.yaw)};
    EXPECT_EQ(motion.apply(sweep, sensor, 0.1 * k), 0u) << k;
  }
  EXPECT_EQ(motion.tracks(), 1u);
}

// Two classes at the same place are two tracks; a track unseen for longer than max_gap ends; a
// time that goes back starts over.
TEST(MotionDirection, TracksKeepToTheirClassAndTime) {
  MotionDirection motion;
  std::vector<Detection> sweep = {detection(10, 0, 0, 0), detection(10, 0, 0, 2)};
  motion.apply(sweep, {}, 0.0);
  EXPECT_EQ(motion.tracks(), 2u);
  sweep = {detection(10, 0, 0, 0)};
  motion.apply(sweep, {}, 0.1);
  EXPECT_EQ(motion.tracks(), 2u);
  motion.apply(sweep, {}, 1.0);  // the pedestrian track, last seen at 0.0, is gone
  EXPECT_EQ(motion.tracks(), 1u);
  motion.apply(sweep, {}, 0.2);  // back in time: a new sequence
  EXPECT_EQ(motion.tracks(), 1u);
}

// The probability that the box faces the right way: 0.5 before the motion shows, then that of the
// Gaussian motion estimate being positive along the box's heading, worked out here from the centre
// covariances the two detections carry. The box moves at 120 deg to its listed heading by 3.5 of
// the displacement's deviations (significant: above 3), so it is turned by a half turn and the
// motion along its new heading is half of it: 1.75 deviations, Phi(1.75) = 0.96.
TEST(MotionDirection, TheDirectionProbabilityIsTheMotionsGaussianTail) {
  MotionDirectionConfig config;
  config.box_jump = 0;  // the covariances as the detections carry them
  MotionDirection motion(config);
  std::vector<Detection> sweep = {detection(20, 3, 0.0)};
  const std::array<float, 25> c0 = sweep[0].covariance;
  motion.apply(sweep, {}, 0.0);
  EXPECT_EQ(sweep[0].direction_probability, 0.5f);
  const double ux = std::cos(2 * M_PI / 3), uy = std::sin(2 * M_PI / 3);
  // The displacement's covariance: both centres' (the same box moved, so the same covariance).
  const double cxx = 2 * c0[kBoxCenterX * kBoxParameters + kBoxCenterX];
  const double cxy = 2 * c0[kBoxCenterX * kBoxParameters + kBoxCenterY];
  const double cyy = 2 * c0[kBoxCenterY * kBoxParameters + kBoxCenterY];
  const double det = cxx * cyy - cxy * cxy;
  const double mahalanobis_per_metre = std::sqrt((cyy * ux * ux - 2 * cxy * ux * uy + cxx * uy * uy) / det);
  const double r = 3.5 / mahalanobis_per_metre;
  sweep = {detection(20 + r * ux, 3 + r * uy, 0.0)};
  EXPECT_EQ(motion.apply(sweep, {}, 0.1), 1u);
  EXPECT_LT(heading_error(sweep[0].box.heading, M_PI), 1e-5);
  // Along the turned heading (-1, 0).
  const double projection = -r * ux;
  const double expected = 0.5 * std::erfc(-projection / std::sqrt(2.0 * cxx));
  // float's 24 bits on a probability below 1: a few 1e-8; the covariance itself passed through
  // float, 1e-7 relative.
  EXPECT_NEAR(sweep[0].direction_probability, expected, 1e-6);
  EXPECT_NEAR(expected, 0.95994, 0.02);  // Phi(1.75) where the covariance is round
}

// A pedestrian-like square box walking along +y, listed along x with distinct scales along and
// across: only a class allowed quarter turns is turned to face +y, its scales along and across
// swapped with the turn; another class keeps its listing (no half turn brings it nearer).
TEST(MotionDirection, QuarterTurnsOnlyForTheClassesAllowedThem) {
  for (const bool allowed : {true, false}) {
    MotionDirectionConfig config;
    if (allowed) config.quarter_turn_classes = {2};
    MotionDirection motion(config);
    std::vector<Detection> sweep;
    for (int k = 0; k < 4; ++k) {
      Detection d = detection(15, -2 + 0.15 * k, 0.0, 2);
      d.box.length = d.box.width = 0.7f;
      d.corners = box_corners(d.box);
      for (int c = 0; c < 4; ++c) d.corner_scales[2 * c] = 0.02f, d.corner_scales[2 * c + 1] = 0.03f;
      d.covariance = box_covariance(d.corners, d.corner_scales);
      sweep = {d};
      motion.apply(sweep, {}, 0.1 * k);
    }
    if (allowed) {
      EXPECT_LT(heading_error(sweep[0].box.heading, M_PI / 2), 1e-5);
      for (int c = 0; c < 4; ++c) {
        EXPECT_EQ(sweep[0].corner_scales[2 * c], 0.03f) << c;
        EXPECT_EQ(sweep[0].corner_scales[2 * c + 1], 0.02f) << c;
      }
      EXPECT_GT(sweep[0].direction_probability, 0.99f);
    } else {
      EXPECT_LT(heading_error(sweep[0].box.heading, 0.0), 1e-5);
      // Moving across its heading: the motion says nothing of front or back.
      EXPECT_NEAR(sweep[0].direction_probability, 0.5f, 0.01f);
    }
  }
}

TEST(MotionDirection, TrackIdsFollowTheObjects) {
  MotionDirection motion;
  std::vector<std::int64_t> first_ids;
  for (int k = 0; k < 5; ++k) {
    std::vector<Detection> sweep = {detection(10 + 0.5 * k, 5, 0), detection(30 - 0.5 * k, -5, 0)};
    motion.apply(sweep, {}, 0.1 * k);
    if (k == 0) first_ids = {sweep[0].track, sweep[1].track};
    EXPECT_EQ(sweep[0].track, first_ids[0]) << k;
    EXPECT_EQ(sweep[1].track, first_ids[1]) << k;
  }
  EXPECT_NE(first_ids[0], first_ids[1]);
  EXPECT_EQ(motion.tracks(), 2u);
}

// Offline, the first sweep (which the causal pass cannot orient) faces as its track later did.
TEST(MotionDirection, ASequenceGivesTheFirstSweepsTheirTracksDirection) {
  std::vector<std::vector<Detection>> sweeps;
  std::vector<SensorPose> poses;
  std::vector<double> times;
  for (int k = 0; k < 6; ++k) {
    // The sensor drives along +x at 10 m/s; the box moves along world -x at 4 m/s, regressed
    // facing world +x.
    const SensorPose sensor{1.0 * k, 0.0, 0.0};
    sweeps.push_back({detection(40 - 0.4 * k - sensor.x, 3, 0.0)});
    poses.push_back(sensor);
    times.push_back(0.1 * k);
  }
  EXPECT_EQ(orient_sequence(sweeps, poses, times), 6u);
  for (int k = 0; k < 6; ++k) {
    EXPECT_LT(heading_error(sweeps[k][0].box.heading, M_PI), 1e-5) << k;
    EXPECT_GT(sweeps[k][0].direction_probability, 0.99f) << k;
  }
  times.pop_back();
  EXPECT_THROW(orient_sequence(sweeps, poses, times), std::invalid_argument);
}

TEST(MotionDirection, QuarterTurnClassesByName) {
  const std::vector<std::string> names = {"vehicle", "bike", "pedestrian", "background"};
  EXPECT_EQ(quarter_turn_classes_named(names), std::vector<std::int32_t>{2});
  EXPECT_EQ(quarter_turn_classes_named(names, {"bike", "vehicle"}), (std::vector<std::int32_t>{0, 1}));
  EXPECT_TRUE(quarter_turn_classes_named(names, {"cyclist"}).empty());
}

TEST(SensorPoses, ReadsIndicesPosesAndTimes) {
  const std::vector<PosedSweep> poses =
      parse_sensor_poses("0 0 0 0\n# a comment\n\n1 0.8 0.0016 0.002\n5 4.0 0.1 0.01 0.7\n", "poses.txt");
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_EQ(poses[1].index, 1);
  EXPECT_DOUBLE_EQ(poses[1].pose.x, 0.8);
  EXPECT_DOUBLE_EQ(poses[1].pose.y, 0.0016);
  EXPECT_DOUBLE_EQ(poses[1].pose.yaw, 0.002);
  EXPECT_DOUBLE_EQ(poses[1].time, 0.1);  // index * 0.1 s
  EXPECT_DOUBLE_EQ(poses[2].time, 0.7);  // its own column
  EXPECT_DOUBLE_EQ(parse_sensor_poses("3 0 0 0\n", "p", 0.05)[0].time, 0.15);
}

TEST(SensorPoses, BadLinesAreNamed) {
  const auto message = [](const std::string& text) {
    try {
      parse_sensor_poses(text, "seq/poses.txt");
    } catch (const model_io::FormatError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("0 0 0\n"), "seq/poses.txt:1: expected INDEX X Y YAW [TIME], found 3 fields");
  EXPECT_EQ(message("0 0 0 0\n1 0 nan 0\n"), "seq/poses.txt:2: Y 'nan' is not a finite number");
  EXPECT_EQ(message("0 0 0 0\n1 0 0 0x\n"), "seq/poses.txt:2: YAW '0x' is not a finite number");
  EXPECT_EQ(message("1.5 0 0 0\n"), "seq/poses.txt:1: INDEX '1.5' is not a whole number from 0");
  EXPECT_EQ(message("-1 0 0 0\n"), "seq/poses.txt:1: INDEX '-1' is not a whole number from 0");
  EXPECT_EQ(message("2 0 0 0\n1 0 0 0\n"), "seq/poses.txt:2: index 1 after 2: indices must increase");
  EXPECT_EQ(message("1 0 0 0 0.5\n2 0 0 0 0.5\n"),
            "seq/poses.txt:2: time 0.500000 s is not after the previous line's 0.500000 s");
  EXPECT_EQ(message("# nothing\n"), "seq/poses.txt: no poses (expected lines INDEX X Y YAW [TIME])");
}

}  // namespace
}  // namespace lasernet::detector
