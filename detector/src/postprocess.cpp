#include "lasernet/detector/postprocess.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace lasernet::detector {

Detection fuse_cluster(const Proposal* proposals, const std::int32_t* members, std::size_t count) {
  std::size_t best = 0;
  for (std::size_t m = 1; m < count; ++m)
    if (proposals[members[m]].score > proposals[members[best]].score) best = m;
  const Corners reference = long_side_first(proposals[members[best]].corners);
  double corner_sum[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  double weight_sum = 0, score_sum = 0;
  for (std::size_t m = 0; m < count; ++m) {
    const Proposal& p = proposals[members[m]];
    const double sigma = p.decoded.sigma;
    const double w = 1.0 / (sigma * sigma);
    const Corners aligned = rotate_corner_list(p.corners, closest_corner_rotation(reference, p.corners));
    for (int i = 0; i < 8; ++i) corner_sum[i] += w * aligned[i];
    weight_sum += w;
    score_sum += p.score;
  }
  Detection d;
  d.cls = proposals[members[best]].cls;
  for (int i = 0; i < 8; ++i) d.corners[i] = static_cast<float>(corner_sum[i] / weight_sum);
  d.box = box_from_corners(d.corners);
  d.corner_scales.fill(static_cast<float>(std::sqrt(1.0 / weight_sum)));
  d.score = static_cast<float>(score_sum / static_cast<double>(count));
  d.points = static_cast<std::int32_t>(count);
  return d;
}

float adaptive_nms_threshold(const NmsConfig& config, const Detection& a, const Detection& b) {
  const float base = static_cast<float>(config.iou_threshold);
  if (!config.adaptive) return base;
  const double overlap = static_cast<double>(a.corner_scales[0]) + b.corner_scales[0];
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
