#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/box.h"
#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/head_decoder.h"

namespace lasernet::detector {

// One object: its class, score, box, the mean of each corner coordinate and the scale of the
// Laplace distribution of each (LaserNet shares one scale across the eight).
struct Detection {
  std::int32_t cls = 0;
  float score = 0;
  Box box;
  Corners corners{};
  std::array<float, 8> corner_scales{};
  std::int32_t points = 0;  // pixels fused into it
};

// Variance-weighted fusion of the proposals `members` (indices into `proposals`): corners
// b = sum_j w_j b_j / sum_j w_j with w_j = 1 / sigma_j^2, and sigma^2 = (sum_j 1 / sigma_j^2)^-1.
// Every member's corners are first listed in the order closest to the best-scoring member's, that
// one listed long side first: a box turned by 90 or 180 deg (length and width swapped for 90) is
// the same rectangle, and a network trained with a symmetric corner loss may predict any of them.
// The score is the members' mean.
Detection fuse_cluster(const Proposal* proposals, const std::int32_t* members, std::size_t count);

// The overlap two boxes may keep without one suppressing the other: the base threshold, or when
// adaptive, the IoU two boxes of these sizes would have standing side by side (long edges
// touching) but each misplaced towards the other by its sigma, i.e. overlapping by
// sigma_a + sigma_b across their widths, if that is larger.
float adaptive_nms_threshold(const NmsConfig& config, const Detection& a, const Detection& b);

// Greedy NMS in descending score, within each class: a detection is dropped when its IoU with a
// kept one of its class exceeds their threshold. Keeps at most `max_keep`. `order` must hold `count` slots; the survivors' indices are
// written to `kept` in score order, their number returned.
std::size_t adaptive_nms(const NmsConfig& config, const Detection* detections, std::size_t count, std::size_t max_keep,
                         std::int32_t* order, std::int32_t* kept);

}  // namespace lasernet::detector
