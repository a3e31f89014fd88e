#include "lasernet/detector/point_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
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

}  // namespace
}  // namespace lasernet::detector
