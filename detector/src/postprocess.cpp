#include "lasernet/detector/postprocess.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace lasernet::detector {

std::array<float, 25> box_covariance(const Corners& corners, const std::array<float, 8>& corner_scales) {
  const Box box = box_from_corners(corners);
  // Corner i's offsets a_i (along) and r_i (across) move the box-frame parameters (centre along,
  // centre across, heading, length, width) by these coefficients times the offset.
  constexpr double kFront[4] = {1, 1, -1, -1}, kLeft[4] = {1, -1, -1, 1};
  const double length = std::max(static_cast<double>(box.length), 1e-6);
  double frame[kBoxParameters][kBoxParameters] = {};
  for (int i = 0; i < 4; ++i) {
    const double along_variance = 2.0 * corner_scales[2 * i] * corner_scales[2 * i];
    const double across_variance = 2.0 * corner_scales[2 * i + 1] * corner_scales[2 * i + 1];
    const double along[kBoxParameters] = {0.25, 0, 0, 0.5 * kFront[i], 0};
    const double across[kBoxParameters] = {0, 0.25, 0.5 * kFront[i] / length, 0, 0.5 * kLeft[i]};
    for (int r = 0; r < kBoxParameters; ++r)
      for (int c = 0; c < kBoxParameters; ++c)
        frame[r][c] += along_variance * along[r] * along[c] + across_variance * across[r] * across[c];
  }
  // Into the sensor frame: the centre's two rows and columns turn by the heading.
  const double cos_h = std::cos(box.heading), sin_h = std::sin(box.heading);
  double turn[kBoxParameters][kBoxParameters] = {};
  turn[0][0] = cos_h;
  turn[0][1] = -sin_h;
  turn[1][0] = sin_h;
  turn[1][1] = cos_h;
  for (int k = 2; k < kBoxParameters; ++k) turn[k][k] = 1;
  std::array<float, 25> out{};
  for (int r = 0; r < kBoxParameters; ++r)
    for (int c = 0; c < kBoxParameters; ++c) {
      double sum = 0;
      for (int i = 0; i < kBoxParameters; ++i)
        for (int j = 0; j < kBoxParameters; ++j) sum += turn[r][i] * frame[i][j] * turn[c][j];
      out[static_cast<std::size_t>(r * kBoxParameters + c)] = static_cast<float>(sum);
    }
  return out;
}

std::array<double, 36> pose_covariance(const Detection& d, double unknown_variance) {
  // Pose (x, y, z, roll, pitch, yaw) index of each box parameter that a pose carries.
  constexpr int kPoseIndex[3] = {0, 1, 5};
  constexpr int kBoxIndex[3] = {kBoxCenterX, kBoxCenterY, kBoxHeading};
  std::array<double, 36> out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      out[static_cast<std::size_t>(kPoseIndex[r] * 6 + kPoseIndex[c])] =
          d.covariance[static_cast<std::size_t>(kBoxIndex[r] * kBoxParameters + kBoxIndex[c])];
  for (int k = 2; k <= 4; ++k) out[static_cast<std::size_t>(k * 6 + k)] = unknown_variance;
  return out;
}

void calibrate_detection(const ClassCalibration& calibration, Detection& d) {
  const double range = std::hypot(static_cast<double>(d.box.center_x), static_cast<double>(d.box.center_y));
  if (calibration.range_offset != 0.0 && range > 0.0) {
    const double dx = calibration.range_offset * d.box.center_x / range;
    const double dy = calibration.range_offset * d.box.center_y / range;
    for (int c = 0; c < 4; ++c) {
      d.corners[2 * c] = static_cast<float>(d.corners[2 * c] + dx);
      d.corners[2 * c + 1] = static_cast<float>(d.corners[2 * c + 1] + dy);
    }
    d.box = box_from_corners(d.corners);
  }
  for (int c = 0; c < 4; ++c) {
    d.corner_scales[2 * c] = static_cast<float>(calibration.along.apply(d.corner_scales[2 * c]));
    d.corner_scales[2 * c + 1] = static_cast<float>(calibration.across.apply(d.corner_scales[2 * c + 1]));
  }
  d.covariance = box_covariance(d.corners, d.corner_scales);
}

Detection fuse_cluster(const Proposal* proposals, const std::int32_t* members, std::size_t count, ScaleFusion fusion) {
  std::size_t best = 0;
  for (std::size_t m = 1; m < count; ++m)
    if (proposals[members[m]].score > proposals[members[best]].score) best = m;
  const Corners reference = long_side_first(proposals[members[best]].corners);
  double corner_sum[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  double weight_sum = 0, weighted_sigma_sum = 0, score_sum = 0;
  for (std::size_t m = 0; m < count; ++m) {
    const Proposal& p = proposals[members[m]];
    const double sigma = p.decoded.sigma;
    const double w = 1.0 / (sigma * sigma);
    const Corners aligned = rotate_corner_list(p.corners, closest_corner_rotation(reference, p.corners));
    for (int i = 0; i < 8; ++i) corner_sum[i] += w * aligned[i];
    weight_sum += w;
    weighted_sigma_sum += w * sigma;
    score_sum += p.score;
  }
  Detection d;
  d.cls = proposals[members[best]].cls;
  for (int i = 0; i < 8; ++i) d.corners[i] = static_cast<float>(corner_sum[i] / weight_sum);
  d.box = box_from_corners(d.corners);
  const double fused_sigma =
      fusion == ScaleFusion::kCorrelated ? weighted_sigma_sum / weight_sum : std::sqrt(1.0 / weight_sum);
  d.corner_scales.fill(static_cast<float>(fused_sigma));
  d.covariance = box_covariance(d.corners, d.corner_scales);
  d.score = static_cast<float>(score_sum / static_cast<double>(count));
  d.points = static_cast<std::int32_t>(count);
  return d;
}

double laplace_region_radius(double mass) {
  if (!(mass > 0.0 && mass < 1.0))
    throw std::invalid_argument("a region's mass must be in (0, 1), not " + std::to_string(mass));
  // F(r) = 1 - e^-r (1 + r) rises from 0 to 1, and -log(1 - mass) <= r (e^-r (1 + r) >= e^-r), so
  // bisection from there: every step halves the bracket, down to adjacent doubles.
  const auto held = [](double r) { return -std::expm1(-r) - r * std::exp(-r); };
  double low = -std::log1p(-mass), high = 2.0 * low + 2.0;
  while (held(high) < mass) high *= 2.0;
  for (int i = 0; i < 200; ++i) {
    const double middle = 0.5 * (low + high);
    if (middle <= low || middle >= high) break;
    (held(middle) < mass ? low : high) = middle;
  }
  return 0.5 * (low + high);
}

std::array<std::array<float, 2>, 4> corner_region(const Detection& d, int corner, double mass) {
  const double r = laplace_region_radius(mass);
  const double ux = std::cos(d.box.heading), uy = std::sin(d.box.heading);
  const double x = d.corners[2 * corner], y = d.corners[2 * corner + 1];
  const double along = r * d.corner_scales[2 * corner], across = r * d.corner_scales[2 * corner + 1];
  return {{{static_cast<float>(x + along * ux), static_cast<float>(y + along * uy)},
           {static_cast<float>(x - across * uy), static_cast<float>(y + across * ux)},
           {static_cast<float>(x - along * ux), static_cast<float>(y - along * uy)},
           {static_cast<float>(x + across * uy), static_cast<float>(y - across * ux)}}};
}

float adaptive_nms_threshold(const NmsConfig& config, const Detection& a, const Detection& b) {
  const float base = static_cast<float>(config.iou_threshold);
  if (!config.adaptive) return base;
  const auto across = [](const Detection& d) {
    return 0.25 *
           (static_cast<double>(d.corner_scales[1]) + d.corner_scales[3] + d.corner_scales[5] + d.corner_scales[7]);
  };
  const double overlap = across(a) + across(b);
  const double la = a.box.length, wa = a.box.width, lb = b.box.length, wb = b.box.width;
  const double inter = std::min(la, lb) * std::min({overlap, wa, wb});
  const double uni = la * wa + lb * wb - inter;
  const double adjacent = uni > 0 ? inter / uni : 0.0;
  return std::max(base, static_cast<float>(adjacent));
}

std::size_t adaptive_nms(const NmsConfig& config, const Detection* detections, std::size_t count, std::size_t max_keep,
                         std::int32_t* order, std::int32_t* kept) {
  std::iota(order, order + count, 0);
  // std::sort with the index as tie-break: deterministic, and unlike stable_sort it never
  // allocates a temporary buffer.
  std::sort(order, order + count, [&](std::int32_t a, std::int32_t b) {
    return detections[a].score != detections[b].score ? detections[a].score > detections[b].score : a < b;
  });
  std::size_t n = 0;
  for (std::size_t r = 0; r < count && n < max_keep; ++r) {
    const Detection& candidate = detections[order[r]];
    bool suppressed = false;
    for (std::size_t k = 0; k < n && !suppressed; ++k) {
      const Detection& winner = detections[kept[k]];
      if (winner.cls != candidate.cls) continue;
      suppressed = box_iou(candidate.corners, winner.corners) > adaptive_nms_threshold(config, candidate, winner);
    }
    if (!suppressed) kept[n++] = order[r];
  }
  return n;
}

}  // namespace lasernet::detector
