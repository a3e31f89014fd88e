#include "lasernet/detector/point_cloud_io.h"

#include <cstring>
#include <sstream>
#include <string_view>

#include "lasernet/detector/lzf.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

using model_io::FormatError;

struct PcdField {
  std::string name;
  std::size_t size = 4;
  char type = 'F';
  std::size_t count = 1;
  std::size_t offset = 0;  // within a binary record
};

double scalar(const char* p, const PcdField& f) {
  switch (f.type) {
    case 'F':
      if (f.size == 8) {
        double d;
        std::memcpy(&d, p, 8);
        return d;
      } else {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      }
    case 'U':
      if (f.size == 1) return static_cast<unsigned char>(*p);
      if (f.size == 2) {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        return v;
      } else {
        std::uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
    default:
      if (f.size == 1) return static_cast<signed char>(*p);
      if (f.size == 2) {
        std::int16_t v;
        std::memcpy(&v, p, 2);
        return v;
      } else {
        std::int32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
  }
}

}  // namespace

std::vector<Point> read_kitti_bin(const std::string& path) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path);
  return parse_kitti_bin(reinterpret_cast<const char*>(bytes.data()), bytes.size(), path);
}

std::vector<Point> parse_kitti_bin(const char* data, std::size_t size, const std::string& path) {
  const std::string_view bytes(data, size);
  if (bytes.size() % 16 != 0)
    throw FormatError(path + ": KITTI .bin size " + std::to_string(bytes.size()) +
                      " bytes is not a multiple of 16 (x, y, z, reflectance as float32): " +
                      std::to_string(bytes.size() % 16) + " stray bytes");
  std::vector<Point> points(bytes.size() / 16);
  if (!points.empty()) std::memcpy(points.data(), bytes.data(), bytes.size());
  return points;
}

std::vector<Point> read_pcd(const std::string& path) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path);
  return parse_pcd(reinterpret_cast<const char*>(bytes.data()), bytes.size(), path);
}

std::vector<Point> parse_pcd(const char* raw, std::size_t size, const std::string& path) {
  const std::string_view bytes(raw, size);
  std::vector<PcdField> fields;
  std::size_t points = 0, width = 0, height = 1, pos = 0, line_number = 0;
  bool have_points = false;
  std::string data;
  while (data.empty()) {
    if (pos >= bytes.size()) throw FormatError(path + ": PCD header ends before its DATA line");
    const char* start = bytes.data() + pos;
    const void* nl = std::memchr(start, '\n', bytes.size() - pos);
    const std::size_t length = nl ? static_cast<const char*>(nl) - start : bytes.size() - pos;
    std::istringstream line(std::string(start, length));
    pos += length + 1;
    ++line_number;
    std::string key;
    if (!(line >> key) || key[0] == '#') continue;
    const std::string where = path + ": PCD header line " + std::to_string(line_number) + " (" + key + ")";
    std::vector<std::string> values;
    for (std::string v; line >> v;) values.push_back(v);
    auto number = [&](const std::string& v) {
      try {
        std::size_t used = 0;
        const unsigned long long n = std::stoull(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        return static_cast<std::size_t>(n);
      } catch (const std::exception&) {
        throw FormatError(where + ": '" + v + "' is not a non-negative integer");
      }
    };
    if (key == "FIELDS") {
      for (const std::string& v : values) fields.push_back({v});
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      if (values.size() != fields.size())
        throw FormatError(where + ": " + std::to_string(values.size()) + " entries for " + std::to_string(fields.size()) +
                          " fields");
      for (std::size_t i = 0; i < values.size(); ++i) {
        if (key == "TYPE") {
          if (values[i].size() != 1 || std::string("FUI").find(values[i][0]) == std::string::npos)
            throw FormatError(where + ": type '" + values[i] + "' is not F, U or I");
          fields[i].type = values[i][0];
        } else if (key == "SIZE") {
          fields[i].size = number(values[i]);
          if (fields[i].size != 1 && fields[i].size != 2 && fields[i].size != 4 && fields[i].size != 8)
            throw FormatError(where + ": size " + values[i] + " is not 1, 2, 4 or 8");
        } else {
          fields[i].count = number(values[i]);
          if (fields[i].count == 0 || fields[i].count > 4096) throw FormatError(where + ": count " + values[i] + " is not 1 to 4096");
        }
      }
    } else if (key == "WIDTH") {
      width = values.empty() ? 0 : number(values[0]);
    } else if (key == "HEIGHT") {
      height = values.empty() ? 0 : number(values[0]);
    } else if (key == "POINTS") {
      points = values.empty() ? 0 : number(values[0]);
      have_points = true;
    } else if (key == "DATA") {
      data = values.empty() ? "?" : values[0];
    }
  }
  if (!have_points) points = width * height;
  if (points > (std::size_t{1} << 31)) throw FormatError(path + ": PCD claims " + std::to_string(points) + " points");
  const PcdField* use[4] = {nullptr, nullptr, nullptr, nullptr};
  const char* wanted[4] = {"x", "y", "z", "intensity"};
  std::size_t record = 0;
  for (PcdField& f : fields) {
    if (f.type == 'F' && f.size != 4 && f.size != 8) throw FormatError(path + ": PCD field " + f.name + " is a float of size " + std::to_string(f.size));
    if (f.type != 'F' && f.size == 8) throw FormatError(path + ": PCD field " + f.name + " is a 64-bit integer");
    f.offset = record;
    record += f.size * f.count;
  }
  for (int w = 0; w < 4; ++w) {
    for (const PcdField& f : fields)
      if (f.name == wanted[w]) use[w] = &f;
    if (use[w] == nullptr) throw FormatError(path + ": PCD has no field '" + wanted[w] + "' (it needs x y z intensity)");
  }
  // The header's count is checked against the data before anything is allocated for it: a forged
  // count must not make a few bytes of file cost gigabytes (found by fuzz_pcd).
  const std::size_t available = pos > bytes.size() ? 0 : bytes.size() - pos;
  std::size_t values_per_point = 0;
  for (const PcdField& f : fields) values_per_point += f.count;
  if (data == "ascii" && points > available / (2 * values_per_point))
    throw FormatError(path + ": PCD header says " + std::to_string(points) + " points, but " + std::to_string(available) +
                      " bytes of ascii data cannot hold that many (truncated?)");
  if (data == "binary" && available / record < points)
    throw FormatError(path + ": PCD binary data holds " + std::to_string(available / record) + " points, the header says " +
                      std::to_string(points) + " (truncated)");
  std::size_t compressed = 0, unpacked = 0;
  const char* lzf_stream = nullptr;
  if (data == "binary_compressed") {
    // Two little-endian uint32 sizes, then LZF data that unpacks field by field: every point's
    // first field, then every point's second, and so on.
    std::uint32_t sizes[2];
    if (available < sizeof(sizes)) throw FormatError(path + ": PCD binary_compressed data has no size header (truncated)");
    std::memcpy(sizes, bytes.data() + pos, sizeof(sizes));
    compressed = sizes[0], unpacked = sizes[1];
    lzf_stream = bytes.data() + pos + sizeof(sizes);
    if (compressed > available - sizeof(sizes)) {
      throw FormatError(path + ": PCD binary_compressed data says " + std::to_string(compressed) + " compressed bytes, " +
                        std::to_string(available - sizeof(sizes)) + " follow (truncated)");
    }
    // Checked before allocating: the header's point count, not the stream, sets the size.
    if (unpacked != points * record) {
      throw FormatError(path + ": PCD binary_compressed data unpacks to " + std::to_string(unpacked) + " bytes, but " +
                        std::to_string(points) + " points of " + std::to_string(record) + " bytes need " +
                        std::to_string(points * record));
    }
    // An LZF back-reference of 3 bytes yields at most 264, so no stream unpacks more than 88 times
    // its size: a forged count must not cost gigabytes.
    if (unpacked / 88 > compressed) {
      throw FormatError(path + ": PCD binary_compressed data of " + std::to_string(compressed) +
                        " bytes cannot unpack to " + std::to_string(unpacked));
    }
  }
  std::vector<Point> out(data == "ascii" || data == "binary" || data == "binary_compressed" ? points : 0);
  if (data == "ascii") {
    std::istringstream body(std::string(bytes.begin() + static_cast<std::ptrdiff_t>(std::min(pos, bytes.size())), bytes.end()));
    std::size_t columns = 0;
    for (const PcdField& f : fields) columns += f.count;
    std::vector<double> row(columns);
    for (std::size_t i = 0; i < points; ++i) {
      for (std::size_t c = 0; c < columns; ++c)
        if (!(body >> row[c]))
          throw FormatError(path + ": PCD ascii data ends at point " + std::to_string(i) + " of " + std::to_string(points));
      float* dst = &out[i].x;
      for (int w = 0; w < 4; ++w) {
        std::size_t column = 0;
        for (const PcdField& f : fields) {
          if (&f == use[w]) break;
          column += f.count;
        }
        dst[w] = static_cast<float>(row[column]);
      }
    }
  } else if (data == "binary") {
    for (std::size_t i = 0; i < points; ++i) {
      const char* base = bytes.data() + pos + i * record;
      float* dst = &out[i].x;
      for (int w = 0; w < 4; ++w) dst[w] = static_cast<float>(scalar(base + use[w]->offset, *use[w]));
    }
  } else if (data == "binary_compressed") {
    std::vector<std::uint8_t> fields_data(unpacked);
    lzf_decompress(reinterpret_cast<const std::uint8_t*>(lzf_stream), compressed, fields_data.data(), unpacked, path);
    for (int w = 0; w < 4; ++w) {
      const PcdField& f = *use[w];
      // Field f's block starts at points * (its offset within a record).
      const char* column = reinterpret_cast<const char*>(fields_data.data()) + points * f.offset;
      for (std::size_t i = 0; i < points; ++i) (&out[i].x)[w] = static_cast<float>(scalar(column + i * f.size * f.count, f));
    }
  } else {
    throw FormatError(path + ": PCD DATA '" + data + "' is not ascii, binary or binary_compressed");
  }
  return out;
}

std::vector<Point> read_point_cloud(const std::string& path) {
  auto ends_with = [&](const char* suffix) {
    const std::size_t n = std::strlen(suffix);
    return path.size() >= n && path.compare(path.size() - n, n, suffix) == 0;
  };
  if (ends_with(".bin")) return read_kitti_bin(path);
  if (ends_with(".pcd")) return read_pcd(path);
  throw FormatError(path + ": unknown sweep format (expected a KITTI .bin or a .pcd file)");
}

}  // namespace lasernet::detector
