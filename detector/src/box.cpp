#include "lasernet/detector/box.h"

#include <cmath>

namespace lasernet::detector {
namespace {

struct Vec {
  double x, y;
};

double cross(Vec o, Vec a, Vec b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

// Corners as a counter-clockwise polygon (box_corners runs clockwise).
int ccw_polygon(const Corners& c, Vec* out) {
  for (int i = 0; i < 4; ++i) out[i] = {c[2 * (3 - i)], c[2 * (3 - i) + 1]};
  return 4;
}

double polygon_area(const Vec* p, int n) {
  double a = 0;
  for (int i = 0; i < n; ++i) a += p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y;
  return 0.5 * a;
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

float intersection_area(const Corners& a, const Corners& b) {
  // Sutherland-Hodgman: clip polygon a by each edge of b; both convex and counter-clockwise.
  Vec subject[16], clipped[16], clip[4];
  int n = ccw_polygon(a, subject);
  ccw_polygon(b, clip);
  if (polygon_area(clip, 4) <= 0 || polygon_area(subject, 4) <= 0) return 0.0f;
  for (int e = 0; e < 4 && n > 0; ++e) {
    const Vec p = clip[e], q = clip[(e + 1) % 4];
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const Vec cur = subject[i], next = subject[(i + 1) % n];
      const double dc = cross(p, q, cur), dn = cross(p, q, next);
      if (dc >= 0) clipped[m++] = cur;
      if ((dc >= 0) != (dn >= 0)) {
        const double t = dc / (dc - dn);
        clipped[m++] = {cur.x + t * (next.x - cur.x), cur.y + t * (next.y - cur.y)};
      }
    }
    n = m;
    for (int i = 0; i < n; ++i) subject[i] = clipped[i];
  }
  return n >= 3 ? static_cast<float>(polygon_area(subject, n)) : 0.0f;
}

float box_iou(const Corners& a, const Corners& b) {
  Vec pa[4], pb[4];
  ccw_polygon(a, pa);
  ccw_polygon(b, pb);
  const double area_a = polygon_area(pa, 4), area_b = polygon_area(pb, 4);
  const double inter = intersection_area(a, b);
  const double uni = area_a + area_b - inter;
  return uni > 0 ? static_cast<float>(inter / uni) : 0.0f;
}

}  // namespace lasernet::detector
