#include "lasernet/label_uncertainty/label_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace lasernet::label_uncertainty {
namespace {

double cross(Point2 o, Point2 a, Point2 b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

}  // namespace

std::vector<Point2> convex_hull(std::vector<Point2> p) {
  std::sort(p.begin(), p.end(), [](Point2 a, Point2 b) { return a.x != b.x ? a.x < b.x : a.y < b.y; });
  p.erase(std::unique(p.begin(), p.end(), [](Point2 a, Point2 b) { return a.x == b.x && a.y == b.y; }), p.end());
  if (p.size() < 3) return p;
  std::vector<Point2> hull(2 * p.size());
  std::size_t k = 0;
  for (const Point2& q : p) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], q) <= 0) --k;
    hull[k++] = q;
  }
  for (std::size_t i = p.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  hull.resize(k - 1);
  return hull;
}

double polygon_area(const std::vector<Point2>& poly) { return detector::polygon_area(poly.data(), poly.size()); }

double convex_intersection_area(const std::vector<Point2>& a, const std::vector<Point2>& b) {
  std::vector<Point2> scratch(detector::clip_scratch_points(a.size(), b.size()));
  return detector::convex_intersection_area(a.data(), a.size(), b.data(), b.size(), scratch.data());
}

std::vector<Point2> box_polygon(const detector::Box& box) {
  const double c = std::cos(box.heading), s = std::sin(box.heading);
  const double hl = 0.5 * box.length, hw = 0.5 * box.width;
  // Rear-right, front-right, front-left, rear-left: counter-clockwise seen from above.
  const double local[4][2] = {{-hl, -hw}, {hl, -hw}, {hl, hw}, {-hl, hw}};
  std::vector<Point2> out;
  for (const auto& l : local) out.push_back({box.center_x + c * l[0] - s * l[1], box.center_y + s * l[0] + c * l[1]});
  return out;
}

Point2 move_to_reference(Point2 p, const detector::Box& from, const detector::Box& to) {
  const double angle = static_cast<double>(to.heading) - from.heading;
  const double c = std::cos(angle), s = std::sin(angle);
  const double dx = p.x - from.center_x, dy = p.y - from.center_y;
  return {c * dx - s * dy + to.center_x, s * dx + c * dy + to.center_y};
}

bool inside(const detector::Box& box, Point2 p) {
  const double c = std::cos(box.heading), s = std::sin(box.heading);
  const double dx = p.x - box.center_x, dy = p.y - box.center_y;
  const double along = c * dx + s * dy, across = -s * dx + c * dy;
  return std::fabs(along) <= 0.5 * box.length && std::fabs(across) <= 0.5 * box.width;
}

double hull_iou(const std::vector<TrackObservation>& track, std::size_t reference) {
  std::vector<Point2> gathered;
  for (const TrackObservation& o : track)
    for (const Point2& p : o.points) gathered.push_back(move_to_reference(p, o.label, track[reference].label));
  const std::vector<Point2> hull = convex_hull(gathered);
  if (hull.size() < 3) return 0.0;
  const std::vector<Point2> label = box_polygon(track[reference].label);
  const double inter = convex_intersection_area(hull, label);
  const double uni = std::fabs(polygon_area(hull)) + std::fabs(polygon_area(label)) - inter;
  return uni > 0 ? inter / uni : 0.0;
}

double ScaleMapping::operator()(double iou) const { return alpha * std::exp(-beta * iou) + gamma; }

ScaleMapping scale_mapping_from_anchors(double b0, double b_half, double b1) {
  std::ostringstream given;
  given << b0 << " -> " << b_half << " -> " << b1;
  if (!(b0 > 0 && b_half > 0 && b1 > 0) || !std::isfinite(b0) || !std::isfinite(b_half) || !std::isfinite(b1))
    throw std::invalid_argument("label scale mapping " + given.str() + ": every scale must be positive and finite");
  if (b0 == b_half && b_half == b1) return {0.0, 0.0, b0};
  if (!(b0 > b_half && b_half > b1))
    throw std::invalid_argument(
        "label scale mapping " + given.str() +
        ": no curve alpha exp(-beta iou) + gamma fits; the scales must fall, b(0) > b(0.5) > b(1) "
        "(or all be equal)");
  const double u = (b_half - b1) / (b0 - b_half);
  if (!(u < 1.0))
    throw std::invalid_argument("label scale mapping " + given.str() +
                                ": no curve alpha exp(-beta iou) + gamma fits; it needs b(0) - b(0.5) > b(0.5) - b(1) "
                                "(the curve is convex)");
  ScaleMapping m;
  m.beta = -2.0 * std::log(u);
  m.alpha = (b0 - b_half) / (1.0 - u);
  m.gamma = b0 - m.alpha;
  return m;
}

}  // namespace lasernet::label_uncertainty
