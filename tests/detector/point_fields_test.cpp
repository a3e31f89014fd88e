#include "lasernet/detector/point_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::vector<PointField>& fields, std::size_t stride) {
  try {
    layout_from_fields(fields, stride);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

template <typename T>
void put(std::vector<unsigned char>& bytes, std::size_t at, T value) {
  std::memcpy(bytes.data() + at, &value, sizeof value);
}

TEST(PointFields, VelodyneRecordsWithARingFieldAreReadByName) {
  // velodyne_pointcloud's layout: x y z intensity float32, ring uint16, time float32; 22 bytes
  // padded to 32.
  const std::vector<PointField> fields = {{"x", 0, FieldType::kFloat32},    {"y", 4, FieldType::kFloat32},
                                          {"z", 8, FieldType::kFloat32},    {"intensity", 16, FieldType::kFloat32},
                                          {"ring", 20, FieldType::kUint16}, {"time", 24, FieldType::kFloat32}};
  std::vector<unsigned char> bytes(2 * 32, 0xAB);
  for (int r = 0; r < 2; ++r) {
    put(bytes, 32 * r + 0, 1.5f + r);
    put(bytes, 32 * r + 4, -2.0f);
    put(bytes, 32 * r + 8, 0.25f);
    put(bytes, 32 * r + 16, 0.75f);
    put(bytes, 32 * r + 20, std::uint16_t{63});
  }
  std::vector<Point> points;
  points_from_records(bytes.data(), 2, layout_from_fields(fields, 32), points);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[1].x, 2.5f);
  EXPECT_EQ(points[1].y, -2.0f);
  EXPECT_EQ(points[1].z, 0.25f);
  EXPECT_EQ(points[1].intensity, 0.75f);
}

TEST(PointFields, DoubleCoordinatesAndIntegerIntensitiesAreConverted) {
  // Ouster-like: float64 coordinates (as some exporters write), reflectivity uint16, no intensity.
  const std::vector<PointField> fields = {{"x", 0, FieldType::kFloat64},
                                          {"y", 8, FieldType::kFloat64},
                                          {"z", 16, FieldType::kFloat64},
                                          {"reflectivity", 24, FieldType::kUint16},
                                          {"ring", 26, FieldType::kUint8}};
  std::vector<unsigned char> bytes(32, 0);
  put(bytes, 0, 10.125);
  put(bytes, 8, 1e-3);
  put(bytes, 16, -1.5);
  put(bytes, 24, std::uint16_t{65535});
  std::vector<Point> points;
  points_from_records(bytes.data(), 1, layout_from_fields(fields, 32), points);
  EXPECT_EQ(points[0].x, 10.125f);
  EXPECT_EQ(points[0].y, 1e-3f);  // the double rounded to the nearest float
  EXPECT_EQ(points[0].intensity, 1.0f);
  put(bytes, 24, std::uint16_t{13107});  // 0.2 of the range
  points_from_records(bytes.data(), 1, layout_from_fields(fields, 32), points);
  EXPECT_FLOAT_EQ(points[0].intensity, 0.2f);
  // "intensity" is preferred to "reflectivity"; an 8-bit one is divided by 255.
  std::vector<PointField> with_intensity = fields;
  with_intensity.push_back({"intensity", 28, FieldType::kUint8});
  bytes[28] = 51;
  points_from_records(bytes.data(), 1, layout_from_fields(with_intensity, 32), points);
  EXPECT_FLOAT_EQ(points[0].intensity, 0.2f);
  // None at all: 0.
  const std::vector<PointField> bare(fields.begin(), fields.begin() + 3);
  points_from_records(bytes.data(), 1, layout_from_fields(bare, 32), points);
  EXPECT_EQ(points[0].intensity, 0.0f);
}

TEST(PointFields, BadLayoutsAreNamed) {
  const PointField x{"x", 0, FieldType::kFloat32}, y{"y", 4, FieldType::kFloat32}, z{"z", 8, FieldType::kFloat32};
  EXPECT_THAT(error_of({x, y}, 16), HasSubstr("points have no field 'z'"));
  EXPECT_THAT(error_of({x, y, {"z", 8, FieldType::kInt32}}, 16),
              HasSubstr("point field 'z' is int32; expected float32 or float64"));
  EXPECT_THAT(error_of({x, y, z, {"intensity", 12, FieldType::kInt16}}, 16),
              HasSubstr("point field 'intensity' is int16; expected float32, float64, uint8 or uint16"));
  EXPECT_THAT(error_of({x, y, {"z", 10, FieldType::kFloat64}}, 16),
              HasSubstr("point field 'z' at offset 10 (8 bytes) does not fit in a 16-byte record"));
  EXPECT_THAT(error_of({x, y, {"z", 1u << 30, FieldType::kFloat32}}, 16), HasSubstr("does not fit"));
  EXPECT_EQ(error_of({x, y, z}, 12), "no error");
}

// An organized cloud (Ouster's: 2 rows) whose rows are padded past width * point_step, with a
// missed return (NaN), is read row by row, skipping the padding, the NaN passed on.
TEST(PointCloud2, OrganizedRowsArePaddedAndNaNsPassOn) {
  PointCloud2View cloud;
  cloud.height = 2, cloud.width = 3, cloud.point_step = 16, cloud.row_step = 3 * 16 + 8;
  cloud.fields = {{"x", 0, FieldType::kFloat32},
                  {"y", 4, FieldType::kFloat32},
                  {"z", 8, FieldType::kFloat32},
                  {"reflectivity", 12, FieldType::kUint16}};
  std::vector<unsigned char> bytes(2 * cloud.row_step, 0xCD);
  for (int r = 0; r < 2; ++r)
    for (int i = 0; i < 3; ++i) {
      const std::size_t at = r * cloud.row_step + i * 16;
      put(bytes, at + 0, static_cast<float>(10 * r + i));
      put(bytes, at + 4, 1.0f);
      put(bytes, at + 8, -1.0f);
      put(bytes, at + 12, std::uint16_t{65535});
    }
  put(bytes, 1 * cloud.row_step + 2 * 16 + 0, std::numeric_limits<float>::quiet_NaN());
  cloud.data = bytes.data(), cloud.data_size = bytes.size();
  std::vector<Point> points;
  points_from_cloud2(cloud, points);
  ASSERT_EQ(points.size(), 6u);
  EXPECT_EQ(points[4].x, 11.0f);  // row 1, point 1: after row 0's padding
  EXPECT_EQ(points[4].intensity, 1.0f);
  EXPECT_TRUE(std::isnan(points[5].x));
}

std::string cloud_error(const PointCloud2View& cloud) {
  std::vector<Point> points;
  try {
    points_from_cloud2(cloud, points);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

// What a malformed message gets: a reason naming the field and the numbers, nothing read.
TEST(PointCloud2, MalformedCloudsAreRefusedByName) {
  std::vector<unsigned char> bytes(4 * 16, 0);
  PointCloud2View good;
  good.width = 4, good.point_step = 16, good.row_step = 64;
  good.fields = {{"x", 0, FieldType::kFloat32}, {"y", 4, FieldType::kFloat32}, {"z", 8, FieldType::kFloat32}};
  good.data = bytes.data(), good.data_size = bytes.size();
  EXPECT_EQ(cloud_error(good), "no error");
  PointCloud2View c = good;
  c.point_step = 10;
  c.row_step = 40;
  EXPECT_THAT(cloud_error(c), HasSubstr("point field 'z' at offset 8 (4 bytes) does not fit in a 10-byte record"));
  c = good;
  c.data_size = 63;
  EXPECT_THAT(cloud_error(c), HasSubstr("data has 63 bytes; height 1 x row_step 64 needs 64"));
  c = good;
  c.row_step = 60;
  EXPECT_THAT(cloud_error(c), HasSubstr("row_step 60 is less than width 4 x point_step 16 = 64"));
  c = good;
  c.fields.pop_back();
  EXPECT_THAT(cloud_error(c), HasSubstr("points have no field 'z'"));
  c = good;
  c.is_bigendian = true;
  EXPECT_THAT(cloud_error(c), HasSubstr("big-endian"));
  // Sizes whose product overflows 32 bits are compared in 64.
  c = good;
  c.height = 1u << 20, c.width = 1u << 12, c.row_step = 1u << 16;
  EXPECT_THAT(cloud_error(c), HasSubstr("needs 68719476736"));
}

// Records that are the detector's points (x y z intensity float32, 16 bytes, rows unpadded) are
// read where they lie; any other layout, a padded row or an unaligned buffer is converted, and the
// two readings agree value for value.
TEST(PointCloud2, RecordsThatArePointsAreReadInPlace) {
  const std::vector<Point> points = {
      {1.5f, -2.0f, 0.25f, 0.75f}, {3.0f, 4.0f, -1.0f, 0.0f}, {-5.0f, 6.5f, 2.0f, 1.0f}, {7.0f, -8.0f, 0.5f, 0.5f}};
  PointCloud2View cloud;
  cloud.height = 2, cloud.width = 2, cloud.point_step = 16, cloud.row_step = 32;
  cloud.fields = {{"x", 0, FieldType::kFloat32},
                  {"y", 4, FieldType::kFloat32},
                  {"z", 8, FieldType::kFloat32},
                  {"intensity", 12, FieldType::kFloat32}};
  cloud.data = points.data(), cloud.data_size = points.size() * sizeof(Point);
  std::vector<Point> storage;
  const CloudPoints read = cloud2_points(cloud, 1.0, storage);
  EXPECT_EQ(read.data, points.data());
  EXPECT_EQ(read.count, 4u);
  EXPECT_TRUE(storage.empty());

  const auto converted = [&](const PointCloud2View& c, double scale) {
    const CloudPoints r = cloud2_points(c, scale, storage);
    EXPECT_EQ(r.data, storage.data());
    return std::vector<Point>(r.data, r.data + r.count);
  };
  // A scale other than 1 divides the intensities: a copy.
  std::vector<Point> scaled = converted(cloud, 2.0);
  ASSERT_EQ(scaled.size(), 4u);
  EXPECT_EQ(scaled[2].x, -5.0f);
  EXPECT_EQ(scaled[0].intensity, 0.375f);
  // Intensity under another offset (y and intensity swapped): a copy with the fields where named.
  PointCloud2View swapped = cloud;
  swapped.fields[1].offset = 12, swapped.fields[3].offset = 4;
  std::vector<Point> swapped_read = converted(swapped, 1.0);
  EXPECT_EQ(swapped_read[0].y, 0.75f);
  EXPECT_EQ(swapped_read[0].intensity, -2.0f);
  // No intensity field: a copy, every intensity 0.
  PointCloud2View no_intensity = cloud;
  no_intensity.fields.pop_back();
  EXPECT_EQ(converted(no_intensity, 1.0)[1].intensity, 0.0f);
  // An integer intensity comes divided by its type's maximum, never by the float scale.
  std::vector<unsigned char> integer_records(16, 0);
  put(integer_records, 12, std::uint16_t{65535});
  PointCloud2View integer = cloud;
  integer.height = 1, integer.width = 1, integer.row_step = 16;
  integer.fields[3].type = FieldType::kUint16;
  integer.data = integer_records.data(), integer.data_size = integer_records.size();
  EXPECT_EQ(converted(integer, 255.0)[0].intensity, 1.0f);
  // Rows padded past their points: a copy that skips the padding.
  std::vector<unsigned char> padded(2 * 40, 0);
  std::memcpy(padded.data(), points.data(), 32);
  std::memcpy(padded.data() + 40, points.data() + 2, 32);
  PointCloud2View rows = cloud;
  rows.row_step = 40, rows.data = padded.data(), rows.data_size = padded.size();
  std::vector<Point> rows_read = converted(rows, 1.0);
  EXPECT_EQ(rows_read[3].y, -8.0f);
  // An unaligned buffer: a copy.
  std::vector<unsigned char> shifted(1 + points.size() * sizeof(Point));
  std::memcpy(shifted.data() + 1, points.data(), points.size() * sizeof(Point));
  PointCloud2View unaligned = cloud;
  unaligned.data = shifted.data() + 1;
  std::vector<Point> unaligned_read = converted(unaligned, 1.0);
  EXPECT_EQ(unaligned_read[3].intensity, 0.5f);
  // A malformed cloud is refused, in place or not.
  PointCloud2View short_data = cloud;
  short_data.data_size -= 1;
  EXPECT_THROW(cloud2_points(short_data, 1.0, storage), std::invalid_argument);
  EXPECT_THROW(cloud2_points(cloud, 0.0, storage), std::invalid_argument);
}

}  // namespace
}  // namespace lasernet::detector
