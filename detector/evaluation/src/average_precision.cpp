#include "lasernet/evaluation/average_precision.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace lasernet::evaluation {
namespace {

constexpr double kPi = 3.14159265358979323846;

// |a - b| as an angle, in [0, pi].
double heading_error(double a, double b) {
  const double d = std::fmod(std::fabs(a - b), 2 * kPi);
  return d > kPi ? 2 * kPi - d : d;
}

}  // namespace

bool EvaluationRegion::contains(const detector::Box& box) const {
  const double range = std::hypot(static_cast<double>(box.center_x), static_cast<double>(box.center_y));
  const double azimuth = std::atan2(static_cast<double>(box.center_y), static_cast<double>(box.center_x));
  return range <= max_range && azimuth <= azimuth_left && azimuth >= azimuth_right;
}

HeadingAccuracy heading_accuracy(std::vector<double> errors) {
  HeadingAccuracy a;
  a.matched = errors.size();
  if (errors.empty()) return a;
  constexpr double kDegrees = 180.0 / kPi;
  const auto right = std::count_if(errors.begin(), errors.end(), [](double e) { return e <= kPi / 2; });
  a.right_share = static_cast<double>(right) / static_cast<double>(errors.size());
  const auto half = static_cast<std::ptrdiff_t>(errors.size() / 2);
  std::nth_element(errors.begin(), errors.begin() + half, errors.end());
  double median = errors[static_cast<std::size_t>(half)];
  // An even count's median is the mean of the two middle values; the lower one is the largest of
  // the half that nth_element put below.
  if (errors.size() % 2 == 0) median = (median + *std::max_element(errors.begin(), errors.begin() + half)) / 2;
  a.median_error_deg = median * kDegrees;
  return a;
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
  double similarity_sum = 0;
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
      const double error = heading_error(detections[d].box.heading, ground_truth[best_g].box.heading);
      pr.heading_errors.push_back(error);
      similarity_sum += (1 + std::cos(error)) / 2;
    } else {
      ++pr.false_positives;
    }
    const double seen = static_cast<double>(pr.true_positives + pr.false_positives);
    pr.precision.push_back(pr.true_positives / seen);
    pr.orientation_similarity.push_back(similarity_sum / seen);
    pr.recall.push_back(pr.ground_truths ? static_cast<double>(pr.true_positives) / pr.ground_truths : 0.0);
  }
  if (pr.ground_truths == 0 || recall_points < 1) return pr;
  double sum = 0, similarity = 0;
  const int first = include_zero ? 0 : 1;
  const int last = include_zero ? recall_points - 1 : recall_points;
  for (int i = first; i <= last; ++i) {
    const double r =
        include_zero ? static_cast<double>(i) / (recall_points - 1) : static_cast<double>(i) / recall_points;
    double best = 0, best_similarity = 0;
    for (std::size_t k = 0; k < pr.recall.size(); ++k)
      if (closes_level[k] && pr.recall[k] >= r - 1e-12) {
        best = std::max(best, pr.precision[k]);
        best_similarity = std::max(best_similarity, pr.orientation_similarity[k]);
      }
    sum += best;
    similarity += best_similarity;
  }
  pr.average_precision = sum / (last - first + 1);
  pr.average_orientation_similarity = similarity / (last - first + 1);
  return pr;
}

}  // namespace lasernet::evaluation
