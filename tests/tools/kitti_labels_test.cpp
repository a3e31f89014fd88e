#include "kitti_labels.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace lasernet::tools {
namespace {

using ::testing::HasSubstr;

std::vector<std::string> fields(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string f; in >> f;) out.push_back(f);
  return out;
}

double field(const std::string& line, int i) { return std::stod(fields(line).at(static_cast<std::size_t>(i))); }

// KITTI's nominal axes as matrices: camera x = -LiDAR y, y = -z, z = x; no rectification, and a
// 700-pixel focal length centred at (600, 180).
KittiCalibration permutation_calibration() {
  KittiCalibration c;
  c.velo_to_cam = {0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0};
  c.r0_rect = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  c.p2 = {700, 0, 600, 0, 0, 700, 180, 0, 0, 0, 1, 0};
  return c;
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(KittiLabels, CalibrationWithTheNominalAxesAgreesWithThePermutationPath) {
  const KittiCalibration calib = permutation_calibration();
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> pos(-30, 30), ahead(5, 60), angle(-3.1f, 3.1f), size(0.5f, 5);
  for (int i = 0; i < 50; ++i) {
    const detector::Box box{ahead(rng), pos(rng), angle(rng), size(rng), size(rng)};
    const auto with = fields(kitti_label_line("vehicle", 0.5f, box, 1.73, &calib));
    const auto without = fields(kitti_label_line("vehicle", 0.5f, box, 1.73, nullptr));
    ASSERT_EQ(with.size(), 16u);
    ASSERT_EQ(without.size(), 16u);
    // Everything but the 2-D box (fields 4-7), which only the calibrated path projects.
    for (std::size_t f : {0u, 1u, 2u, 3u, 8u, 9u, 10u, 11u, 12u, 13u, 14u, 15u}) {
      EXPECT_EQ(with[f], without[f]) << "field " << f << " of box " << i;
    }
  }
}

TEST(KittiLabels, TwoDimensionalBoxIsTheProjectionOfTheCorners) {
  const KittiCalibration calib = permutation_calibration();
  // A 4 x 2 m car 10 m straight ahead: corners at camera depth 8 and 12 m, x in [-1, 1], and
  // y from 0.2 (roof, 1.53 m above a bottom 1.73 m below the LiDAR) to 1.73.
  const std::string line = kitti_label_line("vehicle", 0.9f, {10, 0, 0, 4, 2}, 1.73, &calib);
  // Hand-computed: u = 700 x / z + 600, v = 700 y / z + 180; printed to 0.01.
  EXPECT_NEAR(field(line, 4), 600 - 700.0 / 8, 0.006);
  EXPECT_NEAR(field(line, 5), 180 + 700 * 0.2 / 12, 0.006);
  EXPECT_NEAR(field(line, 6), 600 + 700.0 / 8, 0.006);
  EXPECT_NEAR(field(line, 7), 180 + 700 * 1.73 / 8, 0.006);
  EXPECT_EQ(fields(line)[0], "Car");
  EXPECT_NEAR(field(line, 14), -M_PI / 2, 0.006);  // heading along LiDAR x is rotation_y -pi/2
}

TEST(KittiLabels, TranslationMovesTheLocationAndBoxesBehindTheCameraHaveNoTwoDimensionalBox) {
  KittiCalibration calib = permutation_calibration();
  calib.velo_to_cam[3] = 0.1, calib.velo_to_cam[7] = -0.2, calib.velo_to_cam[11] = 0.3;
  const std::string line = kitti_label_line("pedestrian", 0.5f, {20, 3, 0.5f, 0.8f, 0.6f}, 1.73, &calib);
  EXPECT_NEAR(field(line, 11), -3 + 0.1, 0.006);
  EXPECT_NEAR(field(line, 12), 1.73 - 0.2, 0.006);
  EXPECT_NEAR(field(line, 13), 20 + 0.3, 0.006);
  const std::string behind = kitti_label_line("vehicle", 0.5f, {-10, 0, 0, 4, 2}, 1.73, &calib);
  for (int f = 4; f < 8; ++f) EXPECT_EQ(field(behind, f), -1) << f;
}

// The permutation calibration's image: 700 px focal length at (600, 180), KITTI's 1242 x 375, so
// u = 700 x / z + 600 and v = 700 y / z + 180 in camera coordinates (x = -LiDAR y, y = 1.73 m at
// the box's bottom and 0.2 m at its 1.53 m roof, z = LiDAR x): the edges below follow by hand.
TEST(KittiLabels, TwoDimensionalBoxesAreClippedToTheImage) {
  const KittiCalibration calib = permutation_calibration();
  const KittiImage image;
  // 5 m ahead, 4 x 2 m: the bottom edge at depth 3 m projects to v = 180 + 700 x 1.73 / 3 = 583.7,
  // below the image's last row (374).
  const auto near = kitti_image_box({5, 0, 0, 4, 2}, 1.73, 1.53, calib, image);
  ASSERT_TRUE(near.has_value());
  EXPECT_NEAR((*near)[0], 600 - 700.0 / 3, 1e-9);
  EXPECT_NEAR((*near)[2], 600 + 700.0 / 3, 1e-9);
  EXPECT_DOUBLE_EQ((*near)[3], 374.0);
  // 10 m ahead and 8 m to the left: camera x from -9 to -7, u from 600 - 700 x 9 / 8 < 0 to
  // 600 - 700 x 7 / 12 = 191.7: the left edge is clipped to 0, the right one kept.
  const auto left = kitti_image_box({10, 8, 0, 4, 2}, 1.73, 1.53, calib, image);
  ASSERT_TRUE(left.has_value());
  EXPECT_DOUBLE_EQ((*left)[0], 0.0);
  EXPECT_NEAR((*left)[2], 600 - 700.0 * 7 / 12, 1e-9);
  // Far to the left (u < 0 for every corner), and behind the camera: no part in the image.
  EXPECT_FALSE(kitti_image_box({10, 30, 0, 4, 2}, 1.73, 1.53, calib, image).has_value());
  EXPECT_FALSE(kitti_image_box({-10, 0, 0, 4, 2}, 1.73, 1.53, calib, image).has_value());
  // The label line writes the clipped box.
  const std::string line = kitti_label_line("vehicle", 0.9f, {5, 0, 0, 4, 2}, 1.73, &calib, image);
  EXPECT_NEAR(field(line, 7), 374.0, 0.006);
  // A smaller image clips more.
  const auto small = kitti_image_box({5, 0, 0, 4, 2}, 1.73, 1.53, calib, KittiImage{640, 360});
  ASSERT_TRUE(small.has_value());
  EXPECT_DOUBLE_EQ((*small)[2], 639.0);
  EXPECT_DOUBLE_EQ((*small)[3], 359.0);
}

// A car whose rear reaches behind the camera (centre 1 m ahead, 4 m long): its front half is in
// view, so it has a 2-D box, inside the image, from the cuboid cut at the near plane; projecting
// the corners behind the camera would flip them to the other side of the image.
TEST(KittiLabels, BoxesReachingBehindTheCameraGetTheTwoDimensionalBoxOfTheirVisiblePart) {
  const KittiCalibration calib = permutation_calibration();
  const auto seen = kitti_image_box({1, 0, 0, 4, 2}, 1.73, 1.53, calib, KittiImage{});
  ASSERT_TRUE(seen.has_value());
  // At the near plane (depth 0.01 m) the cuboid spans camera x -1 to 1: far beyond both image
  // edges, so the box fills the width; its bottom (y = 1.73) runs off the bottom as well.
  EXPECT_DOUBLE_EQ((*seen)[0], 0.0);
  EXPECT_DOUBLE_EQ((*seen)[2], 1241.0);
  EXPECT_DOUBLE_EQ((*seen)[3], 374.0);
  // Its top edge is the roof (y = 0.2) at the far end (depth 3 m): v = 180 + 700 x 0.2 / 3.
  EXPECT_NEAR((*seen)[1], 180 + 700 * 0.2 / 3, 1e-9);
}

TEST(KittiLabels, ImageSizesParseOrNameTheText) {
  const KittiImage image = parse_kitti_image_size("1224x370");
  EXPECT_EQ(image.width, 1224);
  EXPECT_EQ(image.height, 370);
  for (const char* bad : {"1242", "0x375", "1242x", "x375", "12a2x375", "-5x10", "1242x375x3"}) {
    try {
      parse_kitti_image_size(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr(std::string("'") + bad + "'"));
    }
  }
}

std::string calibration_error(const std::string& text) {
  try {
    read_kitti_calibration(write_file("calib.txt", text));
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(KittiLabels, CalibrationFileErrorsNameTheLineAndKey) {
  const std::string p2 = "P2: 700 0 600 0 0 700 180 0 0 0 1 0\n", r0 = "R0_rect: 1 0 0 0 1 0 0 0 1\n";
  const std::string tr = "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 0 1 0 0 0\n";
  const KittiCalibration c = read_kitti_calibration(write_file("good.txt", "P0: 1 2 3\n" + p2 + r0 + tr));
  EXPECT_EQ(c.p2[2], 600);
  EXPECT_EQ(c.velo_to_cam[8], 1);
  EXPECT_THAT(calibration_error(p2 + tr), HasSubstr("no R0_rect line"));
  EXPECT_THAT(calibration_error(p2 + "R0_rect: 1 0 0 0 1 0 0 0\n" + tr),
              HasSubstr(":2: R0_rect has 8 values, expected 9"));
  EXPECT_THAT(calibration_error(p2 + r0 + "Tr_velo_to_cam: 0 -1 x 0\n"),
              HasSubstr(":3: Tr_velo_to_cam: 'x' is not a number"));
  EXPECT_THAT(calibration_error(p2 + r0 + "Tr_velo_to_cam: 0 -1 nan 0\n"), HasSubstr("'nan' is not a number"));
  try {
    read_kitti_calibration(::testing::TempDir() + "/missing-calib.txt");
    ADD_FAILURE() << "a missing file was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing-calib.txt: cannot open"));
  }
}

}  // namespace
}  // namespace lasernet::tools
