#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lasernet/detector/range_image.h"

namespace lasernet::detector {

// The element types of a point record's fields, numbered as sensor_msgs/PointField's datatype.
enum class FieldType : std::uint8_t { kInt8 = 1, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::size_t field_size(FieldType type);
const char* field_type_name(FieldType type);

// One named field of a record (a PointCloud2's fields, a numpy structured dtype's), little-endian.
struct PointField {
  std::string name;
  std::size_t offset = 0;
  FieldType type = FieldType::kFloat32;
};

struct FieldRef {
  std::size_t offset = 0;
  FieldType type = FieldType::kFloat32;
};

// Where a record of `stride` bytes keeps what the detector reads.
struct PointRecordLayout {
  std::size_t stride = 0;
  FieldRef x, y, z;
  std::optional<FieldRef> intensity;  // none: every intensity is 0
};

// The layout of records with these fields: x, y and z (float32 or float64), and the intensity from
// the first field named "intensity", "i" or "reflectivity" (as Velodyne's, some KITTI exporters'
// and Ouster's drivers name it: float32 or float64 as it is, uint8 or uint16 divided by 255 or
// 65535). Throws std::invalid_argument naming a missing field, a field of another type, or one that
// does not fit in the record.
PointRecordLayout layout_from_fields(const std::vector<PointField>& fields, std::size_t stride);

// `count` records from `data` as points, into `out` (resized to count). The caller guarantees
// count * layout.stride readable bytes.
void points_from_records(const void* data, std::size_t count, const PointRecordLayout& layout, std::vector<Point>& out);

// A sensor_msgs/PointCloud2 as its header fields describe it, without ROS: what the ROS node and
// the bag reader hand over. `data_size` is the length of the message's data array.
struct PointCloud2View {
  std::uint32_t height = 1, width = 0;  // organized clouds have height > 1 rows of width points
  std::vector<PointField> fields;
  bool is_bigendian = false;
  std::uint32_t point_step = 0, row_step = 0;
  const void* data = nullptr;
  std::size_t data_size = 0;
};

// The cloud's points (row by row, each row's width records; a row's padding past width *
// point_step skipped), into `out`. Points that are NaN or infinite (an organized cloud's missed
// returns) are passed on; the detector drops and counts them. Throws std::invalid_argument naming
// the problem: big-endian data, a row_step below width * point_step, data shorter than height *
// row_step, and layout_from_fields' (a missing field, a field of another type, or one that does
// not fit in point_step bytes). Nothing is read from a cloud that fails a check.
void points_from_cloud2(const PointCloud2View& cloud, std::vector<Point>& out);

// The cloud's data itself as the detector's points where its records are exactly those (x, y, z
// and intensity float32 at offsets 0, 4, 8 and 12 of 16-byte records, rows without padding, data
// aligned for float), so that the detector reads the message's buffer without a copy; nullptr where
// they are not (points_from_cloud2 converts those). Throws as points_from_cloud2 does for a cloud
// that cannot be read.
const Point* points_in_place(const PointCloud2View& cloud);

// Points the detector reads, wherever they are.
struct CloudPoints {
  const Point* data = nullptr;
  std::size_t count = 0;
};

// The cloud's points as the detector reads them, float intensities divided by
// `float_intensity_scale` (a model's projection.intensity_scale; integer ones come divided by their
// type's maximum): the cloud's own data where points_in_place takes it and the scale is 1, else
// points_from_cloud2's conversion into `storage`. Throws as points_from_cloud2 does.
CloudPoints cloud2_points(const PointCloud2View& cloud, double float_intensity_scale, std::vector<Point>& storage);

}  // namespace lasernet::detector
