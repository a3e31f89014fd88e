#include "lasernet/detector/box.h"

#include <cmath>

#include "lasernet/detector/polygon.h"

namespace lasernet::detector {
namespace {

// Corners as a counter-clockwise polygon (box_corners runs clockwise).
void ccw_polygon(const Corners& c, Point2* out) {
  for (int i = 0; i < 4; ++i) out[i] = {c[2 * (3 - i)], c[2 * (3 - i) + 1]};
}

}  // namespace

Corners box_corners(const Box& b) {
  const float c = std::cos(b.heading), s = std::sin(b.heading);
  const float hl = 0.5f * b.length, hw = 0.5f * b.width;
  const float local[4][2] = {{hl, hw}, {hl, -hw}, {-hl, -hw}, {-hl, hw}};
  Corners out;
  for (int i = 0; i < 4; ++i) {
    out[2 * i] = b.center_x + c * local[i][0] - s * local[i][1];
    out[2 * i + 1] = b.center_y + s * local[i][0] + c * local[i][1];
  }
  return out;
}

Box box_from_corners(const Corners& k) {
  Box b;
  b.center_x = 0.25f * (k[0] + k[2] + k[4] + k[6]);
  b.center_y = 0.25f * (k[1] + k[3] + k[5] + k[7]);
  const float front_x = 0.5f * (k[0] + k[2]) - 0.5f * (k[4] + k[6]);
  const float front_y = 0.5f * (k[1] + k[3]) - 0.5f * (k[5] + k[7]);
  b.heading = std::atan2(front_y, front_x);
  b.length = std::hypot(front_x, front_y);
  b.width = std::hypot(0.5f * (k[0] + k[6]) - 0.5f * (k[2] + k[4]), 0.5f * (k[1] + k[7]) - 0.5f * (k[3] + k[5]));
  return b;
}

int closest_corner_rotation(const Corners& reference, const Corners& other) {
  int best = 0;
  double best_distance = 0;
  for (int rotation = 0; rotation < 4; ++rotation) {
    double distance = 0;
    for (int c = 0; c < 4; ++c) {
      const int o = (c + rotation) % 4;
      distance += std::hypot(static_cast<double>(other[2 * o]) - reference[2 * c],
                             static_cast<double>(other[2 * o + 1]) - reference[2 * c + 1]);
    }
    if (rotation == 0 || distance < best_distance) {
      best = rotation;
      best_distance = distance;
    }
  }
  return best;
}

Corners rotate_corner_list(const Corners& corners, int rotation) {
  Corners out;
  for (int c = 0; c < 4; ++c) {
    out[2 * c] = corners[2 * ((c + rotation) % 4)];
    out[2 * c + 1] = corners[2 * ((c + rotation) % 4) + 1];
  }
  return out;
}

Corners long_side_first(const Corners& corners) {
  const Box b = box_from_corners(corners);
  return b.width > b.length ? rotate_corner_list(corners, 1) : corners;
}

float intersection_area(const Corners& a, const Corners& b) {
  Point2 pa[4], pb[4], scratch[clip_scratch_points(4, 4)];
  ccw_polygon(a, pa);
  ccw_polygon(b, pb);
  // A degenerate or inside-out box (negative extent) overlaps nothing.
  if (polygon_area(pa, 4) <= 0 || polygon_area(pb, 4) <= 0) return 0.0f;
  return static_cast<float>(convex_intersection_area(pa, 4, pb, 4, scratch));
}

float box_iou(const Corners& a, const Corners& b) {
  Point2 pa[4], pb[4];
  ccw_polygon(a, pa);
  ccw_polygon(b, pb);
  const double area_a = polygon_area(pa, 4), area_b = polygon_area(pb, 4);
  const double inter = intersection_area(a, b);
  const double uni = area_a + area_b - inter;
  return uni > 0 ? static_cast<float>(inter / uni) : 0.0f;
}

}  // namespace lasernet::detector
