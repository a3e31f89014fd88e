#include "lasernet/detector/detector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <array>
#include <fstream>
#include <limits>

#include "../engine/engine_test_support.h"
#include "lasernet/detector/point_cloud_io.h"
#include "synthetic_sweep.h"

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

// A narrow network with a 32 x 256 image over the front 90 degrees.
std::string detector_config_json() {
  return engine::testing::one_block_config_json(32, 256, 8, 16, R"(
    "projection": {"elevation": {"uniform_deg": [2.0, -24.9]}, "azimuth_deg": [45, -45],
                   "normalization": {"range": [20, 20], "height": [-1, 1]}},
    "postprocess": {"score_threshold": 0.2, "max_detections": 50})");
}

std::string write_model(const std::string& name) {
  const std::string path = ::testing::TempDir() + "/" + name + ".lnw";
  const model_io::WeightFile w = engine::testing::random_weights(detector_config_json());
  std::vector<model_io::TensorToWrite> tensors;
  for (const model_io::TensorView& t : w.tensors()) tensors.push_back({t.name, t.shape, t.data});
  model_io::write_weight_file(path, detector_config_json(), tensors);
  return path;
}

TEST(Detector, RunsASweepDeterministicallyWithinItsLimits) {
  Detector detector = Detector::load(write_model("det"), {2});
  const std::vector<Point> sweep = testing::synthetic_sweep(1500);
  ASSERT_TRUE(detector.detect(sweep.data(), sweep.size()).ok);
  const std::vector<Detection> first = detector.detections();
  // Random weights still give foreground pixels at 0.2 (a uniform 4-way softmax gives 0.25).
  EXPECT_GT(first.size(), 0u);
  EXPECT_LE(first.size(), 50u);
  EXPECT_GT(detector.stats().cells_filled, 1000u);
  for (const Detection& d : first) {
    EXPECT_GE(d.score, 0.2f);
    EXPECT_GT(d.corner_scales[0], 0.0f);
    EXPECT_TRUE(std::isfinite(d.box.center_x) && std::isfinite(d.box.center_y));
    EXPECT_LT(d.cls, 3);
  }
  for (std::size_t i = 1; i < first.size(); ++i) EXPECT_GE(first[i - 1].score, first[i].score);
  ASSERT_TRUE(detector.detect(sweep.data(), sweep.size()).ok);
  ASSERT_EQ(detector.detections().size(), first.size());
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(detector.detections()[i].corners, first[i].corners);
  EXPECT_GT(detector.times().network, 0.0);
}

TEST(Detector, EmptyAndPoisonedSweepsGiveNoDetectionsAndNoCrash) {
  Detector detector = Detector::load(write_model("det-empty"));
  ASSERT_TRUE(detector.detect(nullptr, 0).ok);
  EXPECT_TRUE(detector.detections().empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Point> poisoned(1000, Point{nan, 1, 1, 1});
  ASSERT_TRUE(detector.detect(poisoned.data(), poisoned.size()).ok);
  EXPECT_TRUE(detector.detections().empty());
  EXPECT_EQ(detector.stats().dropped_not_finite, 1000u);
  const Status status = detector.detect(nullptr, 5);
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("points is null but count is 5"));
}

TEST(Detector, DegenerateSweepsAreHandled) {
  DetectorOptions options;
  options.max_points = 100000;
  Detector detector = Detector::load(write_model("det-degenerate"), options);
  // Every point the same: one cell, one proposal at most.
  const std::vector<Point> duplicates(50000, Point{10, 1, -1, 0.5f});
  ASSERT_TRUE(detector.detect(duplicates.data(), duplicates.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 1u);
  EXPECT_LE(detector.detections().size(), 1u);
  // Many distinct points in one cell: the closest wins.
  std::vector<Point> one_cell;
  for (int i = 0; i < 1000; ++i) one_cell.push_back({20.0f - 0.001f * static_cast<float>(i), 0.001f, -0.5f, 0.1f});
  ASSERT_TRUE(detector.detect(one_cell.data(), one_cell.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 1u);
  // Everything behind the sensor is outside the front view.
  std::vector<Point> behind = testing::synthetic_sweep(300);
  for (Point& p : behind) p.x = -std::fabs(p.x) - 1.0f;
  ASSERT_TRUE(detector.detect(behind.data(), behind.size()).ok);
  EXPECT_EQ(detector.stats().cells_filled, 0u);
  EXPECT_TRUE(detector.detections().empty());
  // Beyond the configured maximum: a clear status, and no stale detections.
  const std::vector<Point> too_many(100001, Point{10, 0, 0, 0});
  const Status status = detector.detect(too_many.data(), too_many.size());
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("100001 points, more than the configured maximum of 100000"));
  EXPECT_TRUE(detector.detections().empty());
}

TEST(Detector, OpenReportsABadModelInsteadOfThrowing) {
  std::unique_ptr<Detector> detector;
  const Status status = Detector::open("/nonexistent.lnw", {}, detector);
  EXPECT_FALSE(status.ok);
  EXPECT_THAT(status.message, HasSubstr("/nonexistent.lnw: cannot open"));
  EXPECT_EQ(detector, nullptr);
}

std::string error_of(const std::string& path) {
  try {
    read_point_cloud(path);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}

std::string write_file(const std::string& name, const std::string& bytes) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

TEST(PointCloudIo, ReadsKittiBinAndRejectsStrayBytes) {
  const float values[8] = {1, 2, 3, 0.5f, -4, 5, -6, 0.25f};
  const std::string path = write_file("two.bin", std::string(reinterpret_cast<const char*>(values), sizeof(values)));
  const std::vector<Point> points = read_point_cloud(path);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[1].x, -4);
  EXPECT_EQ(points[1].intensity, 0.25f);
  EXPECT_THAT(error_of(write_file("odd.bin", std::string(reinterpret_cast<const char*>(values), 20))),
              HasSubstr("odd.bin: KITTI .bin size 20 bytes is not a multiple of 16"));
  EXPECT_THAT(error_of(write_file("a.xyz", "")), HasSubstr("unknown sweep format"));
}

TEST(PointCloudIo, ReadsAsciiAndBinaryPcdWithExtraFields) {
  const std::string header =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
      "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";
  const std::vector<Point> ascii = read_point_cloud(write_file("a.pcd", header + "DATA ascii\n1 2 3 4 7\n-1 -2 -3 0.5 9\n"));
  ASSERT_EQ(ascii.size(), 2u);
  EXPECT_EQ(ascii[1].z, -3);
  EXPECT_EQ(ascii[1].intensity, 0.5f);
  std::string binary = header + "DATA binary\n";
  const float rows[2][4] = {{1, 2, 3, 4}, {5, 6, 7, 8}};
  for (const auto& row : rows) {
    binary.append(reinterpret_cast<const char*>(row), 16);
    binary.append("\x01\x00", 2);
  }
  const std::vector<Point> bin = read_point_cloud(write_file("b.pcd", binary));
  ASSERT_EQ(bin.size(), 2u);
  EXPECT_EQ(bin[1].x, 5);
  EXPECT_EQ(bin[1].intensity, 8);
  EXPECT_THAT(error_of(write_file("short.pcd", binary.substr(0, binary.size() - 3))), HasSubstr("holds 1 points, the header says 2 (truncated)"));
  EXPECT_THAT(error_of(write_file("nointensity.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 0\nDATA ascii\n")),
              HasSubstr("PCD has no field 'intensity'"));
  EXPECT_THAT(error_of(write_file("lzf.pcd", header + "DATA binary_compressed\n")), HasSubstr("has no size header"));
  EXPECT_THAT(error_of(write_file("badsize.pcd", "FIELDS x y z intensity\nSIZE 4 4 4\n")), HasSubstr("3 entries for 4 fields"));
  EXPECT_THAT(error_of(write_file("noend.pcd", header)), HasSubstr("header ends before its DATA line"));
  // Found by fuzz_pcd: a forged point count used to be allocated before the data was looked at.
  EXPECT_THAT(error_of(write_file("huge.pcd", "FIELDS x y z intensity\nPOINTS 300000000\nDATA ascii\n1 2 3 4\n")),
              HasSubstr("300000000 points, but 8 bytes of ascii data cannot hold that many"));
}

// PCL's binary_compressed layout: the two sizes, then LZF data unpacking to each field's values for
// every point in turn. Encoded here as literal runs, which are valid LZF.
std::string compressed_pcd(const std::string& header, const std::string& fields_data, std::uint32_t claimed_size) {
  std::string stream;
  for (std::size_t i = 0; i < fields_data.size(); i += 32) {
    const std::string run = fields_data.substr(i, 32);
    stream += static_cast<char>(run.size() - 1);
    stream += run;
  }
  const std::uint32_t sizes[2] = {static_cast<std::uint32_t>(stream.size()), claimed_size};
  return header + "DATA binary_compressed\n" + std::string(reinterpret_cast<const char*>(sizes), 8) + stream;
}

TEST(PointCloudIo, ReadsBinaryCompressedPcdFieldByField) {
  const std::string header =
      "VERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\nPOINTS 3\n";
  const float x[3] = {1, 5, -2}, y[3] = {2, 6, 0.5f}, z[3] = {3, 7, -1}, intensity[3] = {4, 8, 0.25f};
  const std::uint16_t ring[3] = {1, 2, 3};
  std::string fields_data;
  for (const float* column : {x, y, z, intensity}) fields_data.append(reinterpret_cast<const char*>(column), 12);
  fields_data.append(reinterpret_cast<const char*>(ring), 6);
  const std::vector<Point> points = read_point_cloud(write_file("c.pcd", compressed_pcd(header, fields_data, 54)));
  ASSERT_EQ(points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(points[i].x, x[i]);
    EXPECT_EQ(points[i].y, y[i]);
    EXPECT_EQ(points[i].z, z[i]);
    EXPECT_EQ(points[i].intensity, intensity[i]);
  }
  EXPECT_THAT(error_of(write_file("c-size.pcd", compressed_pcd(header, fields_data, 60))),
              HasSubstr("unpacks to 60 bytes, but 3 points of 18 bytes need 54"));
  const std::string whole = compressed_pcd(header, fields_data, 54);
  EXPECT_THAT(error_of(write_file("c-short.pcd", whole.substr(0, whole.size() - 5))), HasSubstr("(truncated)"));
  EXPECT_THAT(error_of(write_file("c-lzf.pcd", compressed_pcd(header, fields_data.substr(0, 40), 54))),
              HasSubstr("LZF data ends after 40 bytes of the 54 expected"));
  // A forged point count whose size matches the claim, on a few bytes of stream.
  const std::string forged_header =
      "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nPOINTS 100000000\n";
  EXPECT_THAT(error_of(write_file("c-forged.pcd", compressed_pcd(forged_header, "abcd", 1600000000u))),
              HasSubstr("cannot unpack to 1600000000"));
}

}  // namespace
}  // namespace lasernet::detector
