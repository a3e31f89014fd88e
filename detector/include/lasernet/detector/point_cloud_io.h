#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "lasernet/detector/range_image.h"

namespace lasernet::detector {

// A sweep read from a file, with what the reader had to make up.
struct PointCloud {
  std::vector<Point> points;
  std::size_t without_intensity = 0;  // points whose file has no intensity field: read as 0
};

struct PointCloudOptions {
  // Floating-point (and 32-bit integer) intensities are divided by this: 255 for drivers that write
  // 0-255 as floats (the model configuration's projection.intensity_scale). 8- and 16-bit integer
  // PCD intensities are divided by their type's largest value instead, whatever this is.
  double float_intensity_scale = 1.0;
};

// KITTI velodyne .bin: little-endian float32 records (x, y, z, reflectance), taken as they are. A
// size that is not a multiple of 16 bytes is an error naming the file, its size and the stray bytes.
std::vector<Point> read_kitti_bin(const std::string& path);

// PCD v0.7 (and 0.6 without VIEWPOINT), DATA ascii (nan and inf read as such, as PCL writes
// organized clouds), binary or binary_compressed (LZF, as PCL writes it), with fields x, y, z and an
// intensity named intensity, i or reflectance (others are skipped; none reads as 0 and is counted), of
// type F (4 or 8 bytes), U or I (1, 2 or 4 bytes). Missing coordinates, short data and corrupt LZF
// streams are errors naming the file.
PointCloud read_pcd(const std::string& path, const PointCloudOptions& options = {});

// The same parsers on bytes in memory; `source` names them in errors.
std::vector<Point> parse_kitti_bin(const char* bytes, std::size_t size, const std::string& source);
PointCloud parse_pcd(const char* bytes, std::size_t size, const std::string& source,
                     const PointCloudOptions& options = {});

// By extension: .bin is KITTI (its reflectance divided by float_intensity_scale), .pcd is PCD.
// Files are read through model_io's bounded reader (kMaxSweepFileBytes). Throws model_io::FormatError.
PointCloud read_point_cloud(const std::string& path, const PointCloudOptions& options = {});

}  // namespace lasernet::detector
