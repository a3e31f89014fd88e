#pragma once

#include <array>
#include <string>

#include "lasernet/detector/box.h"

namespace lasernet::tools {

// The three matrices of a KITTI object-benchmark calibration file (calib/NNNNNN.txt) that place a
// LiDAR box in the left colour camera's image.
struct KittiCalibration {
  std::array<double, 12> p2{};           // 3 x 4 projection of rectified camera 2, row-major
  std::array<double, 9> r0_rect{};       // 3 x 3 rectifying rotation
  std::array<double, 12> velo_to_cam{};  // 3 x 4 rigid transform, LiDAR to reference camera
};

// Reads P2, R0_rect and Tr_velo_to_cam. Throws std::runtime_error naming the file, and the line and
// key when a value is missing, malformed or of the wrong count.
KittiCalibration read_kitti_calibration(const std::string& path);

// One KITTI label line (type, truncated, occluded, alpha, 2-D box, height width length, location,
// rotation_y, score) for a bird's-eye-view detection whose bottom lies sensor_height below the
// LiDAR. With a calibration, the box goes through R0_rect * Tr_velo_to_cam and its 2-D box is the
// P2 projection of its eight corners (-1s when a corner is behind the camera); without one, through
// KITTI's nominal axis permutation with 2-D boxes of -1. The object height is a per-class nominal
// value: LaserNet estimates no height.
std::string kitti_label_line(const std::string& class_name, float score, const detector::Box& box, double sensor_height,
                             const KittiCalibration* calibration);

}  // namespace lasernet::tools
