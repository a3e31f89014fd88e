#include "lasernet/detector/point_cloud_io.h"

#include <cctype>
#include <charconv>
#include <cstring>
#include <limits>
#include <new>
#include <sstream>
#include <string_view>

#include "lasernet/detector/lzf.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

using model_io::FormatError;

constexpr std::size_t kMaxPcdPoints = std::size_t{1} << 31;

struct PcdField {
  std::string name;
  std::size_t size = 4;
  char type = 'F';
  std::size_t count = 1;
  std::size_t offset = 0;  // within a binary record
};

struct PcdHeader {
  std::vector<PcdField> fields;
  std::size_t points = 0;
  std::string data;         // ascii, binary or binary_compressed
  std::size_t data_at = 0;  // first byte after the DATA line
  std::size_t record = 0;   // bytes of one binary point
  std::size_t values_per_point = 0;
};

// Which fields become x, y, z and intensity, and what each value is divided by.
struct FieldChoice {
  const PcdField* field[4] = {nullptr, nullptr, nullptr, nullptr};
  double divisor[4] = {1, 1, 1, 1};
};

double scalar(const char* p, const PcdField& f) {
  auto as = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (f.type) {
    case 'F':
      return f.size == 8 ? as(double{}) : as(float{});
    case 'U':
      return f.size == 1 ? as(std::uint8_t{}) : f.size == 2 ? as(std::uint16_t{}) : as(std::uint32_t{});
    default:
      return f.size == 1 ? as(std::int8_t{}) : f.size == 2 ? as(std::int16_t{}) : as(std::int32_t{});
  }
}

std::size_t header_number(const std::string& v, const std::string& where) {
  std::size_t n = 0;
  const auto [end, error] = std::from_chars(v.data(), v.data() + v.size(), n);
  if (v.empty() || error != std::errc() || end != v.data() + v.size())
    throw FormatError(where + ": '" + v + "' is not a non-negative integer");
  return n;
}

void set_field_property(const std::string& key, const std::vector<std::string>& values, std::vector<PcdField>& fields,
                        const std::string& where) {
  if (values.size() != fields.size())
    throw FormatError(where + ": " + std::to_string(values.size()) + " entries for " + std::to_string(fields.size()) +
                      " fields");
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (key == "TYPE") {
      if (values[i].size() != 1 || std::string("FUI").find(values[i][0]) == std::string::npos)
        throw FormatError(where + ": type '" + values[i] + "' is not F, U or I");
      fields[i].type = values[i][0];
    } else if (key == "SIZE") {
      fields[i].size = header_number(values[i], where);
      if (fields[i].size != 1 && fields[i].size != 2 && fields[i].size != 4 && fields[i].size != 8)
        throw FormatError(where + ": size " + values[i] + " is not 1, 2, 4 or 8");
    } else {
      fields[i].count = header_number(values[i], where);
      if (fields[i].count == 0 || fields[i].count > 4096)
        throw FormatError(where + ": count " + values[i] + " is not 1 to 4096");
    }
  }
}

PcdHeader parse_header(std::string_view bytes, const std::string& path) {
  PcdHeader h;
  std::size_t width = 0, height = 1, pos = 0, line_number = 0;
  bool have_points = false;
  while (h.data.empty()) {
    if (pos >= bytes.size()) throw FormatError(path + ": PCD header ends before its DATA line");
    const std::size_t nl = bytes.find('\n', pos);
    const std::size_t length = (nl == std::string_view::npos ? bytes.size() : nl) - pos;
    std::istringstream line(std::string(bytes.substr(pos, length)));
    pos += length + 1;
    ++line_number;
    std::string key;
    if (!(line >> key) || key[0] == '#') continue;
    const std::string where = path + ": PCD header line " + std::to_string(line_number) + " (" + key + ")";
    std::vector<std::string> values;
    for (std::string v; line >> v;) values.push_back(v);
    const std::string first = values.empty() ? "" : values[0];
    if (key == "FIELDS") {
      for (const std::string& v : values) h.fields.push_back({v});
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      set_field_property(key, values, h.fields, where);
    } else if (key == "WIDTH") {
      width = header_number(first, where);
    } else if (key == "HEIGHT") {
      height = header_number(first, where);
    } else if (key == "POINTS") {
      h.points = header_number(first, where);
      have_points = true;
    } else if (key == "DATA") {
      h.data = values.empty() ? "?" : first;
    }
  }
  h.data_at = pos;
  if (!have_points && __builtin_mul_overflow(width, height, &h.points))
    throw FormatError(path + ": PCD WIDTH " + std::to_string(width) + " x HEIGHT " + std::to_string(height) +
                      " overflows a point count");
  if (h.points > kMaxPcdPoints)
    throw FormatError(path + ": PCD claims " + std::to_string(h.points) + " points, more than the " +
                      std::to_string(kMaxPcdPoints) + " a sweep file may hold");
  for (PcdField& f : h.fields) {
    if (f.type == 'F' && f.size != 4 && f.size != 8)
      throw FormatError(path + ": PCD field " + f.name + " is a float of size " + std::to_string(f.size));
    if (f.type != 'F' && f.size == 8) throw FormatError(path + ": PCD field " + f.name + " is a 64-bit integer");
    f.offset = h.record;
    h.record += f.size * f.count;
    h.values_per_point += f.count;
  }
  std::size_t total = 0;
  if (__builtin_mul_overflow(h.points, h.record, &total))
    throw FormatError(path + ": PCD of " + std::to_string(h.points) + " points of " + std::to_string(h.record) +
                      " bytes each overflows a size");
  return h;
}

const PcdField* find_field(const PcdHeader& h, std::initializer_list<const char*> names) {
  for (const char* name : names)
    for (const PcdField& f : h.fields)
      if (f.name == name) return &f;
  return nullptr;
}

FieldChoice choose_fields(const PcdHeader& h, const PointCloudOptions& options, const std::string& path) {
  FieldChoice c;
  const char* axes[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    c.field[a] = find_field(h, {axes[a]});
    if (c.field[a] == nullptr)
      throw FormatError(path + std::string(": PCD has no field '") + axes[a] + "' (it needs x y z)");
  }
  c.field[3] = find_field(h, {"intensity", "i", "reflectance"});
  if (const PcdField* f = c.field[3]) {
    const bool narrow_integer = f->type != 'F' && f->size <= 2;
    if (narrow_integer)
      c.divisor[3] = f->type == 'U' ? (f->size == 1 ? 255.0 : 65535.0) : (f->size == 1 ? 127.0 : 32767.0);
    else
      c.divisor[3] = options.float_intensity_scale;
  }
  return c;
}

// Reads whitespace-separated numbers, accepting nan and inf (std::istream does not).
class AsciiNumbers {
 public:
  explicit AsciiNumbers(std::string_view text) : text_(text) {}
  bool next(double& v) {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    std::size_t end = pos_;
    while (end < text_.size() && !std::isspace(static_cast<unsigned char>(text_[end]))) ++end;
    if (end == pos_) return false;
    const char* begin = text_.data() + pos_ + (text_[pos_] == '+' ? 1 : 0);
    const auto [stop, error] = std::from_chars(begin, text_.data() + end, v);
    if (error == std::errc::result_out_of_range)
      v = *begin == '-' ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    else if (error != std::errc() || stop != text_.data() + end)
      return false;
    pos_ = end;
    return true;
  }
  std::string_view token() const {
    std::size_t end = pos_;
    while (end < text_.size() && !std::isspace(static_cast<unsigned char>(text_[end]))) ++end;
    return text_.substr(pos_, std::min<std::size_t>(end - pos_, 32));
  }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
};

void decode_ascii(std::string_view body, const PcdHeader& h, const FieldChoice& c, std::vector<Point>& out,
                  const std::string& path) {
  std::size_t column[4] = {0, 0, 0, 0};
  for (int w = 0; w < 4; ++w) {
    if (c.field[w] == nullptr) continue;
    for (const PcdField& f : h.fields) {
      if (&f == c.field[w]) break;
      column[w] += f.count;
    }
  }
  AsciiNumbers numbers(body);
  std::vector<double> row(h.values_per_point);
  for (std::size_t i = 0; i < h.points; ++i) {
    for (std::size_t k = 0; k < row.size(); ++k)
      if (!numbers.next(row[k])) {
        const std::string_view token = numbers.token();
        throw FormatError(path + ": PCD ascii data " +
                          (token.empty()
                               ? "ends at point " + std::to_string(i) + " of " + std::to_string(h.points)
                               : "has '" + std::string(token) + "' at point " + std::to_string(i) + ", not a number"));
      }
    for (int w = 0; w < 4; ++w)
      if (c.field[w] != nullptr) (&out[i].x)[w] = static_cast<float>(row[column[w]] / c.divisor[w]);
  }
}

void decode_records(const char* base, std::size_t stride, const FieldChoice& c, std::vector<Point>& out) {
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int w = 0; w < 4; ++w)
      if (c.field[w] != nullptr)
        (&out[i].x)[w] = static_cast<float>(scalar(base + i * stride + c.field[w]->offset, *c.field[w]) / c.divisor[w]);
}

// Two little-endian uint32 sizes, then LZF data that unpacks field by field: every point's first
// field, then every point's second, and so on.
struct CompressedBlock {
  const std::uint8_t* stream = nullptr;
  std::size_t compressed = 0, unpacked = 0;
};

// Checks both sizes against the header and the file before anything is allocated for the points:
// a forged count must not make a few bytes of file cost gigabytes (found by fuzz_pcd, twice).
CompressedBlock compressed_block(std::string_view data, const PcdHeader& h, const std::string& path) {
  std::uint32_t sizes[2];
  if (data.size() < sizeof(sizes))
    throw FormatError(path + ": PCD binary_compressed data has no size header (truncated)");
  std::memcpy(sizes, data.data(), sizeof(sizes));
  CompressedBlock b{reinterpret_cast<const std::uint8_t*>(data.data() + sizeof(sizes)), sizes[0], sizes[1]};
  if (b.compressed > data.size() - sizeof(sizes))
    throw FormatError(path + ": PCD binary_compressed data says " + std::to_string(b.compressed) +
                      " compressed bytes, " + std::to_string(data.size() - sizeof(sizes)) + " follow (truncated)");
  if (b.unpacked != h.points * h.record)
    throw FormatError(path + ": PCD binary_compressed data unpacks to " + std::to_string(b.unpacked) + " bytes, but " +
                      std::to_string(h.points) + " points of " + std::to_string(h.record) + " bytes need " +
                      std::to_string(h.points * h.record));
  // An LZF back-reference of 3 bytes yields at most 264, so no stream unpacks more than 88 times its size.
  if (b.unpacked / 88 > b.compressed)
    throw FormatError(path + ": PCD binary_compressed data of " + std::to_string(b.compressed) +
                      " bytes cannot unpack to " + std::to_string(b.unpacked));
  return b;
}

void decode_compressed(const CompressedBlock& b, const PcdHeader& h, const FieldChoice& c, std::vector<Point>& out,
                       const std::string& path) {
  std::vector<std::uint8_t> fields_data;
  try {
    fields_data.resize(b.unpacked);
  } catch (const std::bad_alloc&) {
    model_io::throw_out_of_memory(path, b.unpacked, "to unpack its binary_compressed data");
  }
  lzf_decompress(b.stream, b.compressed, fields_data.data(), b.unpacked, path);
  for (int w = 0; w < 4; ++w) {
    const PcdField* f = c.field[w];
    if (f == nullptr) continue;
    // Field f's block starts at points * (its offset within a record).
    const char* column = reinterpret_cast<const char*>(fields_data.data()) + h.points * f->offset;
    for (std::size_t i = 0; i < h.points; ++i)
      (&out[i].x)[w] = static_cast<float>(scalar(column + i * f->size * f->count, *f) / c.divisor[w]);
  }
}

}  // namespace

std::vector<Point> read_kitti_bin(const std::string& path) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path, model_io::kMaxSweepFileBytes);
  return parse_kitti_bin(reinterpret_cast<const char*>(bytes.data()), bytes.size(), path);
}

std::vector<Point> parse_kitti_bin(const char* data, std::size_t size, const std::string& path) {
  if (size % 16 != 0)
    throw FormatError(path + ": KITTI .bin size " + std::to_string(size) +
                      " bytes is not a multiple of 16 (x, y, z, reflectance as float32): " + std::to_string(size % 16) +
                      " stray bytes");
  std::vector<Point> points;
  try {
    points.resize(size / 16);
  } catch (const std::bad_alloc&) {
    model_io::throw_out_of_memory(path, size / 16 * sizeof(Point), "for its " + std::to_string(size / 16) + " points");
  }
  if (!points.empty()) std::memcpy(points.data(), data, size);
  return points;
}

PointCloud read_pcd(const std::string& path, const PointCloudOptions& options) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path, model_io::kMaxSweepFileBytes);
  return parse_pcd(reinterpret_cast<const char*>(bytes.data()), bytes.size(), path, options);
}

PointCloud parse_pcd(const char* raw, std::size_t size, const std::string& path, const PointCloudOptions& options) {
  const std::string_view bytes(raw, size);
  const PcdHeader h = parse_header(bytes, path);
  const FieldChoice choice = choose_fields(h, options, path);
  const std::string_view data = bytes.substr(std::min(h.data_at, bytes.size()));
  if (h.data == "ascii" && h.points > data.size() / (2 * h.values_per_point))
    throw FormatError(path + ": PCD header says " + std::to_string(h.points) + " points, but " +
                      std::to_string(data.size()) + " bytes of ascii data cannot hold that many (truncated?)");
  if (h.data == "binary" && data.size() / h.record < h.points)
    throw FormatError(path + ": PCD binary data holds " + std::to_string(data.size() / h.record) +
                      " points, the header says " + std::to_string(h.points) + " (truncated)");
  if (h.data != "ascii" && h.data != "binary" && h.data != "binary_compressed")
    throw FormatError(path + ": PCD DATA '" + h.data + "' is not ascii, binary or binary_compressed");
  const CompressedBlock block = h.data == "binary_compressed" ? compressed_block(data, h, path) : CompressedBlock{};
  PointCloud cloud;
  try {
    cloud.points.resize(h.points);
  } catch (const std::bad_alloc&) {
    model_io::throw_out_of_memory(path, static_cast<std::uint64_t>(h.points) * sizeof(Point),
                                  "for its " + std::to_string(h.points) + " points");
  }
  if (h.data == "ascii")
    decode_ascii(data, h, choice, cloud.points, path);
  else if (h.data == "binary")
    decode_records(data.data(), h.record, choice, cloud.points);
  else
    decode_compressed(block, h, choice, cloud.points, path);
  if (choice.field[3] == nullptr) cloud.without_intensity = h.points;
  return cloud;
}

PointCloud read_point_cloud(const std::string& path, const PointCloudOptions& options) {
  auto ends_with = [&](const char* suffix) {
    const std::size_t n = std::strlen(suffix);
    return path.size() >= n && path.compare(path.size() - n, n, suffix) == 0;
  };
  if (ends_with(".pcd")) return read_pcd(path, options);
  if (!ends_with(".bin")) throw FormatError(path + ": unknown sweep format (expected a KITTI .bin or a .pcd file)");
  PointCloud cloud;
  cloud.points = read_kitti_bin(path);
  if (options.float_intensity_scale != 1.0)
    for (Point& p : cloud.points) p.intensity = static_cast<float>(p.intensity / options.float_intensity_scale);
  return cloud;
}

}  // namespace lasernet::detector
