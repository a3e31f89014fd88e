#pragma once

#include <array>
#include <optional>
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

// The camera image the 2-D boxes lie in: KITTI's left colour images are 1242 x 375 (a few
// sequences 1224-1241 x 370-376).
struct KittiImage {
  int width = 1242, height = 375;
};

// Parses "WxH" (positive integers); throws std::invalid_argument naming the text otherwise.
KittiImage parse_kitti_image_size(const std::string& text);

// A 2-D box in pixels: left, top, right, bottom.
using ImageBox = std::array<double, 4>;

// The part of the box's 3-D cuboid (bottom sensor_height below the LiDAR, `object_height` tall)
// that the camera sees, as the pixel rectangle around its P2 projection clipped to the image: the
// cuboid's edges are cut at the camera's near plane first, so a box reaching behind the camera
// still gets the 2-D box of its visible part. Nothing when no part of it is in the image.
std::optional<ImageBox> kitti_image_box(const detector::Box& box, double sensor_height, double object_height,
                                        const KittiCalibration& calibration, const KittiImage& image);

// The nominal height KITTI's labels give the class (LaserNet estimates no height) and its KITTI
// type name (Car, Cyclist, Pedestrian; other classes keep their name).
double kitti_object_height(const std::string& class_name);

// One KITTI label line (type, truncated, occluded, alpha, 2-D box, height width length, location,
// rotation_y, score) for a bird's-eye-view detection whose bottom lies sensor_height below the
// LiDAR. With a calibration, the box goes through R0_rect * Tr_velo_to_cam and its 2-D box is
// kitti_image_box's (-1s where no part is in the image); without one, through KITTI's nominal axis
// permutation with 2-D boxes of -1. rotation_y and alpha follow the detection's heading, front
// included.
std::string kitti_label_line(const std::string& class_name, float score, const detector::Box& box, double sensor_height,
                             const KittiCalibration* calibration, const KittiImage& image = {});

}  // namespace lasernet::tools
