#pragma once

#include <string>
#include <vector>

#include "lasernet/detector/range_image.h"

namespace lasernet::detector {

// KITTI velodyne .bin: little-endian float32 records (x, y, z, reflectance). A size that is not a
// multiple of 16 bytes is an error naming the file, its size and the stray bytes.
std::vector<Point> read_kitti_bin(const std::string& path);

// PCD v0.7 (and 0.6 without VIEWPOINT), DATA ascii, binary or binary_compressed (LZF, as PCL writes
// it), with fields x, y, z and intensity (other fields are skipped) of type F (4 or 8 bytes), U or I
// (1, 2 or 4 bytes). Missing fields, short data and corrupt LZF streams are errors naming the file.
std::vector<Point> read_pcd(const std::string& path);

// The same parsers on bytes in memory; `source` names them in errors.
std::vector<Point> parse_kitti_bin(const char* bytes, std::size_t size, const std::string& source);
std::vector<Point> parse_pcd(const char* bytes, std::size_t size, const std::string& source);

// By extension: .bin is KITTI, .pcd is PCD. Throws model_io::FormatError.
std::vector<Point> read_point_cloud(const std::string& path);

}  // namespace lasernet::detector
