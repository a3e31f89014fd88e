#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/box.h"
#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/head_decoder.h"

namespace lasernet::detector {

// One object: its class, score, box, the mean of each corner coordinate and the distribution of
// each corner about its mean, stated in the box's frame: corner c's offsets along the box's heading
// and across it (to its left) are independent Laplaces of scales corner_scales[2c] and
// corner_scales[2c + 1]. `covariance` follows from them (box_covariance, docs/uncertainty.md).
struct Detection {
  std::int32_t cls = 0;
  float score = 0;
  Box box;
  Corners corners{};
  std::array<float, 8> corner_scales{};
  std::int32_t points = 0;  // pixels fused into it
  // Row-major 5 x 5 covariance of (centre x, centre y, heading, length, width) in the sensor frame:
  // metres and radians squared.
  std::array<float, 25> covariance{};
  // Set across sweeps by MotionDirection (motion_direction.h): the probability that the box faces
  // the right way (its front where the corners list it first), 0.5 where nothing has told front
  // from back; and the id of the track it was associated with, -1 where no tracking ran.
  float direction_probability = 0.5f;
  std::int64_t track = -1;
};

// Indices into Detection::covariance's rows and columns.
enum BoxParameter : int { kBoxCenterX, kBoxCenterY, kBoxHeading, kBoxLength, kBoxWidth, kBoxParameters };

// Fusion of the proposals `members` (indices into `proposals`) weighted by w_j = 1 / sigma_j^2:
// corners b = sum_j w_j b_j / sum_j w_j; the fused scale sum_j w_j sigma_j / sum_j w_j under
// ScaleFusion::kCorrelated, (sum_j w_j)^-1/2 under kIndependent, the same along and across.
// Every member's corners are first listed in the order closest to the best-scoring member's, that
// one listed long side first: a box turned by 90 or 180 deg (length and width swapped for 90) is
// the same rectangle, and a network trained with a symmetric corner loss may predict any of them.
// The score is the members' mean. The covariance is box_covariance's.
Detection fuse_cluster(const Proposal* proposals, const std::int32_t* members, std::size_t count,
                       ScaleFusion fusion = ScaleFusion::kCorrelated);

// The detection moved by its class's range offset along the ray from the sensor to its centre, its
// scales through the class's maps (along and across apart), and its covariance recomputed.
void calibrate_detection(const ClassCalibration& calibration, Detection& detection);

// The covariance of (centre x, centre y, heading, length, width) that the corner distributions
// imply, to first order in the corners' offsets (docs/uncertainty.md derives it): a Laplace of
// scale b has variance 2 b^2, and the box's parameters are linear in its corners but for the
// heading, linearised at the mean.
std::array<float, 25> box_covariance(const Corners& corners, const std::array<float, 8>& corner_scales);

// The r at which the region |u| / b_u + |v| / b_v <= r holds `mass` (in (0, 1)) of two independent
// Laplaces of scales b_u and b_v: |u| / b_u + |v| / b_v is the sum of two unit exponentials, a
// Gamma(2, 1), so mass = 1 - e^-r (1 + r). 1.678 for 50%, 3.890 for 90%.
double laplace_region_radius(double mass);

// Corner c's region holding `mass` of its distribution (a rhombus, the level set of the two
// Laplaces' density): its vertices r b_along ahead of the corner along the heading, r b_across to
// its left, then behind and to its right, x and y in the sensor frame. What the viewer and RViz
// draw.
std::array<std::array<float, 2>, 4> corner_region(const Detection& detection, int corner, double mass);

// The detection's pose covariance in the layout of ROS's geometry_msgs/PoseWithCovariance: 6 x 6,
// row-major over (x, y, z, roll, pitch, yaw). A bird's-eye-view box states nothing of z, roll or
// pitch: their rows and columns are 0 but for the diagonal, `unknown_variance`.
std::array<double, 36> pose_covariance(const Detection& detection, double unknown_variance);
// What lasernet-detect's JSON and the C API state for z, roll and pitch: a variance so large that a
// filter fusing the pose takes nothing from those components.
inline constexpr double kUnknownPoseVariance = 1e6;

// The overlap two boxes may keep without one suppressing the other: the base threshold, or when
// adaptive, the IoU two boxes of these sizes would have standing side by side (long edges
// touching) but each misplaced towards the other by its sigma, i.e. overlapping by
// sigma_a + sigma_b across their widths, if that is larger. A detection's sigma here is its mean
// scale across its heading.
float adaptive_nms_threshold(const NmsConfig& config, const Detection& a, const Detection& b);

// Greedy NMS in descending score, within each class: a detection is dropped when its IoU with a
// kept one of its class exceeds their threshold. Keeps at most `max_keep`. `order` must hold `count` slots; the
// survivors' indices are written to `kept` in score order, their number returned.
std::size_t adaptive_nms(const NmsConfig& config, const Detection* detections, std::size_t count, std::size_t max_keep,
                         std::int32_t* order, std::int32_t* kept);

}  // namespace lasernet::detector
