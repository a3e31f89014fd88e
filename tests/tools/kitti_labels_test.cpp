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
