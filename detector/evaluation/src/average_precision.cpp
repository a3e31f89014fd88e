#include "lasernet/evaluation/average_precision.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace lasernet::evaluation {

bool EvaluationRegion::contains(const detector::Box& box) const {
  const double range = std::hypot(static_cast<double>(box.center_x), static_cast<double>(box.center_y));
  const double azimuth = std::atan2(static_cast<double>(box.center_y), static_cast<double>(box.center_x));
  return range <= max_range && azimuth <= azimuth_left && azimuth >= azimuth_right;
}

PrecisionRecall average_precision(const std::vector<ScoredBox>& detections, const std::vector<ScoredBox>& ground_truth,
                                  std::int32_t cls, double iou_threshold, const EvaluationRegion& region,
                                  int recall_points, bool include_zero) {
  PrecisionRecall pr;
  std::map<std::int64_t, std::vector<std::size_t>> truth_by_frame;
  std::vector<detector::Corners> truth_corners(ground_truth.size());
  for (std::size_t g = 0; g < ground_truth.size(); ++g) {
    if (ground_truth[g].cls != cls || !region.contains(ground_truth[g].box)) continue;
    truth_by_frame[ground_truth[g].frame].push_back(g);
    truth_corners[g] = detector::box_corners(ground_truth[g].box);
    ++pr.ground_truths;
  }
  std::vector<std::size_t> order;
  for (std::size_t d = 0; d < detections.size(); ++d)
    if (detections[d].cls == cls && region.contains(detections[d].box)) order.push_back(d);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return detections[a].score > detections[b].score; });
  std::vector<bool> taken(ground_truth.size(), false);
  // Detections of equal score are kept or dropped together by any score threshold, so only the
  // point after the last of them is on the precision-recall curve; the points inside would make
  // AP depend on the order in which ties were listed.
  std::vector<bool> closes_level(order.size(), true);
  for (std::size_t k = 0; k + 1 < order.size(); ++k)
    closes_level[k] = detections[order[k]].score != detections[order[k + 1]].score;
  for (std::size_t d : order) {
    const detector::Corners corners = detector::box_corners(detections[d].box);
    double best = 0;
    std::size_t best_g = 0;
    bool found = false;
    const auto it = truth_by_frame.find(detections[d].frame);
    if (it != truth_by_frame.end())
      for (std::size_t g : it->second) {
        if (taken[g]) continue;
        const double iou = detector::box_iou(corners, truth_corners[g]);
        if (iou >= iou_threshold && iou > best) {
          best = iou;
          best_g = g;
          found = true;
        }
      }
    if (found) {
      taken[best_g] = true;
      ++pr.true_positives;
      pr.matches.emplace_back(ground_truth[best_g].source, detections[d].source);
    } else {
      ++pr.false_positives;
    }
    const double seen = static_cast<double>(pr.true_positives + pr.false_positives);
    pr.precision.push_back(pr.true_positives / seen);
    pr.recall.push_back(pr.ground_truths ? static_cast<double>(pr.true_positives) / pr.ground_truths : 0.0);
  }
  if (pr.ground_truths == 0 || recall_points < 1) return pr;
  double sum = 0;
  const int first = include_zero ? 0 : 1;
  const int last = include_zero ? recall_points - 1 : recall_points;
  for (int i = first; i <= last; ++i) {
    const double r =
        include_zero ? static_cast<double>(i) / (recall_points - 1) : static_cast<double>(i) / recall_points;
    double best = 0;
    for (std::size_t k = 0; k < pr.recall.size(); ++k)
      if (closes_level[k] && pr.recall[k] >= r - 1e-12) best = std::max(best, pr.precision[k]);
    sum += best;
  }
  pr.average_precision = sum / (last - first + 1);
  return pr;
}

}  // namespace lasernet::evaluation
