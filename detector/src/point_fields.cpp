#include "lasernet/detector/point_fields.h"

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace lasernet::detector {

std::size_t field_size(FieldType type) {
  switch (type) {
    case FieldType::kInt8:
    case FieldType::kUint8:
      return 1;
    case FieldType::kInt16:
    case FieldType::kUint16:
      return 2;
    case FieldType::kInt32:
    case FieldType::kUint32:
    case FieldType::kFloat32:
      return 4;
    case FieldType::kFloat64:
      return 8;
  }
  return 0;
}

const char* field_type_name(FieldType type) {
  static const char* const names[] = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  const auto index = static_cast<std::size_t>(type) - 1;
  return index < 8 ? names[index] : "unknown";
}

namespace {

const PointField* find_field(const std::vector<PointField>& fields, const char* name) {
  for (const PointField& f : fields)
    if (f.name == name) return &f;
  return nullptr;
}

FieldRef checked(const PointField& field, std::size_t stride, bool intensity) {
  const bool floating = field.type == FieldType::kFloat32 || field.type == FieldType::kFloat64;
  const bool small_unsigned = field.type == FieldType::kUint8 || field.type == FieldType::kUint16;
  if (!floating && !(intensity && small_unsigned))
    throw std::invalid_argument("point field '" + field.name + "' is " + field_type_name(field.type) + "; expected " +
                                (intensity ? "float32, float64, uint8 or uint16" : "float32 or float64"));
  if (field.offset > stride || field_size(field.type) > stride - field.offset)
    throw std::invalid_argument("point field '" + field.name + "' at offset " + std::to_string(field.offset) + " (" +
                                std::to_string(field_size(field.type)) + " bytes) does not fit in a " +
                                std::to_string(stride) + "-byte record");
  return {field.offset, field.type};
}

double value_at(const unsigned char* record, const FieldRef& f) {
  switch (f.type) {
    case FieldType::kFloat32: {
      float v;
      std::memcpy(&v, record + f.offset, sizeof v);
      return v;
    }
    case FieldType::kFloat64: {
      double v;
      std::memcpy(&v, record + f.offset, sizeof v);
      return v;
    }
    case FieldType::kUint8:
      return record[f.offset] / 255.0;
    case FieldType::kUint16: {
      std::uint16_t v;
      std::memcpy(&v, record + f.offset, sizeof v);
      return v / 65535.0;
    }
    default:
      return 0.0;  // layout_from_fields admits no other type
  }
}

Point point_at(const unsigned char* record, const PointRecordLayout& layout) {
  return {static_cast<float>(value_at(record, layout.x)), static_cast<float>(value_at(record, layout.y)),
          static_cast<float>(value_at(record, layout.z)),
          layout.intensity ? static_cast<float>(value_at(record, *layout.intensity)) : 0.0f};
}

}  // namespace

PointRecordLayout layout_from_fields(const std::vector<PointField>& fields, std::size_t stride) {
  PointRecordLayout layout;
  layout.stride = stride;
  FieldRef* coordinates[3] = {&layout.x, &layout.y, &layout.z};
  const char* names[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    const PointField* f = find_field(fields, names[i]);
    if (f == nullptr) throw std::invalid_argument(std::string("points have no field '") + names[i] + "'");
    *coordinates[i] = checked(*f, stride, false);
  }
  for (const char* name : {"intensity", "i", "reflectivity"})
    if (const PointField* f = find_field(fields, name)) {
      layout.intensity = checked(*f, stride, true);
      break;
    }
  return layout;
}

void points_from_records(const void* data, std::size_t count, const PointRecordLayout& layout,
                         std::vector<Point>& out) {
  out.resize(count);
  const auto* base = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < count; ++i) out[i] = point_at(base + i * layout.stride, layout);
}

namespace {

// The cloud's record layout, once its header is checked against its data (throws naming what is
// wrong).
PointRecordLayout checked_layout(const PointCloud2View& cloud) {
  if (cloud.is_bigendian) throw std::invalid_argument("the cloud is big-endian; only little-endian data is read");
  const PointRecordLayout layout = layout_from_fields(cloud.fields, cloud.point_step);
  // 64-bit products of 32-bit fields: no overflow.
  const std::uint64_t row_bytes = std::uint64_t{cloud.width} * cloud.point_step;
  if (cloud.row_step < row_bytes)
    throw std::invalid_argument("row_step " + std::to_string(cloud.row_step) + " is less than width " +
                                std::to_string(cloud.width) + " x point_step " + std::to_string(cloud.point_step) +
                                " = " + std::to_string(row_bytes));
  const std::uint64_t needed = std::uint64_t{cloud.height} * cloud.row_step;
  if (cloud.data_size < needed)
    throw std::invalid_argument("data has " + std::to_string(cloud.data_size) + " bytes; height " +
                                std::to_string(cloud.height) + " x row_step " + std::to_string(cloud.row_step) +
                                " needs " + std::to_string(needed));
  if (needed > 0 && cloud.data == nullptr) throw std::invalid_argument("data is null");
  return layout;
}

bool is_float32_at(const FieldRef& field, std::size_t offset) {
  return field.type == FieldType::kFloat32 && field.offset == offset;
}

// Whether a checked cloud's data can be read as the detector's points where it lies.
bool readable_in_place(const PointCloud2View& cloud, const PointRecordLayout& layout) {
  static_assert(sizeof(Point) == 16 && offsetof(Point, intensity) == 12, "Point is four packed floats");
  const bool records_are_points = cloud.point_step == sizeof(Point) && is_float32_at(layout.x, 0) &&
                                  is_float32_at(layout.y, 4) && is_float32_at(layout.z, 8) && layout.intensity &&
                                  is_float32_at(*layout.intensity, 12);
  const bool rows_are_contiguous = cloud.height <= 1 || cloud.row_step == std::uint64_t{cloud.width} * sizeof(Point);
  const bool aligned = reinterpret_cast<std::uintptr_t>(cloud.data) % alignof(Point) == 0;
  return records_are_points && rows_are_contiguous && aligned;
}

// A checked cloud's points, row by row, converted into `out`.
void convert_points(const PointCloud2View& cloud, const PointRecordLayout& layout, std::vector<Point>& out) {
  out.resize(std::size_t{cloud.height} * cloud.width);
  const auto* base = static_cast<const unsigned char*>(cloud.data);
  std::size_t n = 0;
  for (std::uint32_t r = 0; r < cloud.height; ++r) {
    const unsigned char* row = base + std::size_t{r} * cloud.row_step;
    for (std::uint32_t i = 0; i < cloud.width; ++i)
      out[n++] = point_at(row + std::size_t{i} * cloud.point_step, layout);
  }
}

}  // namespace

const Point* points_in_place(const PointCloud2View& cloud) {
  return readable_in_place(cloud, checked_layout(cloud)) ? static_cast<const Point*>(cloud.data) : nullptr;
}

void points_from_cloud2(const PointCloud2View& cloud, std::vector<Point>& out) {
  convert_points(cloud, checked_layout(cloud), out);
}

CloudPoints cloud2_points(const PointCloud2View& cloud, double float_intensity_scale, std::vector<Point>& storage) {
  if (!(float_intensity_scale > 0.0))
    throw std::invalid_argument("the float intensity scale is " + std::to_string(float_intensity_scale) +
                                "; it must be positive");
  // The header checked and the fields looked up once, whichever way the points are read.
  const PointRecordLayout layout = checked_layout(cloud);
  if (float_intensity_scale == 1.0 && readable_in_place(cloud, layout))
    return {static_cast<const Point*>(cloud.data), std::size_t{cloud.height} * cloud.width};
  convert_points(cloud, layout, storage);
  const bool float_intensity = layout.intensity && (layout.intensity->type == FieldType::kFloat32 ||
                                                    layout.intensity->type == FieldType::kFloat64);
  if (float_intensity && float_intensity_scale != 1.0)
    for (Point& p : storage) p.intensity = static_cast<float>(p.intensity / float_intensity_scale);
  return {storage.data(), storage.size()};
}

}  // namespace lasernet::detector
