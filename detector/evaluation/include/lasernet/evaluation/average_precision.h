#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/box.h"

namespace lasernet::evaluation {

struct ScoredBox {
  std::int64_t frame = 0;  // which sweep
  std::int32_t cls = 0;
  float score = 1.0f;  // ground truth ignores it
  detector::Box box;
  std::size_t source = 0;  // caller's index, kept through filtering and matching
};

// Which boxes count: centre within `max_range` metres and inside the azimuth field of view
// [azimuth_right, azimuth_left] (radians), as the paper evaluates: front 90 degrees, 70 m.
struct EvaluationRegion {
  double max_range = 70.0;
  double azimuth_left = 0.7853981633974483, azimuth_right = -0.7853981633974483;
  bool contains(const detector::Box& box) const;
};

struct PrecisionRecall {
  std::vector<double> precision, recall;  // after each detection in descending score, ties included
  // KITTI's orientation similarity after each detection: the sum over the true positives so far of
  // (1 + cos(heading error)) / 2, over the detections so far (a false positive adds 0).
  std::vector<double> orientation_similarity;
  double average_precision = 0;
  // The orientation similarity interpolated at the recall points as precision is for AP (KITTI's
  // AOS): AP itself where every matched heading is right, half of it where headings are right only
  // up to 180 degrees half the time, 0 where every one is turned round.
  double average_orientation_similarity = 0;
  // |heading error| in [0, pi] of every true positive, in the order of `matches`.
  std::vector<double> heading_errors;
  std::size_t true_positives = 0, false_positives = 0, ground_truths = 0;
  // (ground-truth source, detection source) of every true positive.
  std::vector<std::pair<std::size_t, std::size_t>> matches;
};

// Average precision of one class in bird's-eye view: detections in descending score (ties by
// their order) each match the unmatched ground truth of their frame with the largest rotated IoU,
// if that is at least `iou_threshold`; otherwise they are false positives. AP interpolates
// precision at `recall_points` evenly spaced recalls 1/n .. 1 (KITTI's 40-point rule; 11 gives the
// VOC 2007 rule with recalls 0 .. 1 when `include_zero` is set), taking at each the best precision
// at that recall or beyond, over the curve's points at each distinct score (a score threshold
// keeps all of a tie or none of it). Boxes outside `region` are left out on both sides.
PrecisionRecall average_precision(const std::vector<ScoredBox>& detections, const std::vector<ScoredBox>& ground_truth,
                                  std::int32_t cls, double iou_threshold, const EvaluationRegion& region,
                                  int recall_points = 40, bool include_zero = false);

// Of matched detections' heading errors (radians, in [0, pi]): how many, the share within 90
// degrees of the truth (facing the right way) and the median error in degrees; zeros without one.
struct HeadingAccuracy {
  std::size_t matched = 0;
  double right_share = 0, median_error_deg = 0;
};
HeadingAccuracy heading_accuracy(std::vector<double> heading_errors);

}  // namespace lasernet::evaluation
