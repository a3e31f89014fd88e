#pragma once

#include <string>
#include <vector>

#include "lasernet/detector/box.h"
#include "lasernet/detector/polygon.h"

namespace lasernet::label_uncertainty {

using detector::Point2;

// Andrew's monotone chain: the convex hull of `points`, counter-clockwise, without collinear
// points; fewer than 3 distinct points give a degenerate hull (area 0).
std::vector<Point2> convex_hull(std::vector<Point2> points);
double polygon_area(const std::vector<Point2>& polygon);  // signed: positive when counter-clockwise
// Area of the intersection of two convex counter-clockwise polygons (Sutherland-Hodgman).
double convex_intersection_area(const std::vector<Point2>& a, const std::vector<Point2>& b);
// The label rectangle as a counter-clockwise polygon.
std::vector<Point2> box_polygon(const detector::Box& box);

// The paper's rigid move of a point observed inside label j into label k's sweep:
//   p_k = R_z(theta_k - theta_j) (p_j - c_j) + c_k.
Point2 move_to_reference(Point2 p, const detector::Box& from, const detector::Box& to);

// Whether p lies inside the box in bird's-eye view (edges included).
bool inside(const detector::Box& box, Point2 p);

// One sweep of a track: the label there and the points inside it (bird's-eye view, sensor frame).
struct TrackObservation {
  detector::Box label;
  std::vector<Point2> points;
};

// IoU between label `reference` of the track and the convex hull of the points of every
// observation moved into it. 0 when fewer than 3 points (no hull) were seen.
double hull_iou(const std::vector<TrackObservation>& track, std::size_t reference);

// b(iou) = alpha exp(-beta iou) + gamma.
struct ScaleMapping {
  double alpha = 0, beta = 0, gamma = 0;
  double operator()(double iou) const;
};

// Solves alpha, beta, gamma from the paper's notation b(0) -> b(0.5) -> b(1). With
// u = exp(-beta / 2): u = (b(0.5) - b(1)) / (b(0) - b(0.5)), alpha = (b(0) - b(0.5)) / (1 - u),
// gamma = b(0) - alpha. A curve exists when b(0) > b(0.5) > b(1) > 0 and b(0) - b(0.5) >
// b(0.5) - b(1) (the exponential is convex), or when all three are equal (a constant scale).
// Otherwise throws std::invalid_argument saying which condition fails.
ScaleMapping scale_mapping_from_anchors(double b0, double b_half, double b1);

}  // namespace lasernet::label_uncertainty
