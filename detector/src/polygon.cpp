#include "lasernet/detector/polygon.h"

#include <cmath>

namespace lasernet::detector {
namespace {

double cross(Point2 o, Point2 a, Point2 b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

}  // namespace

double polygon_area(const Point2* p, std::size_t n) {
  double a = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 q = p[(i + 1) % n];
    a += p[i].x * q.y - q.x * p[i].y;
  }
  return 0.5 * a;
}

double convex_intersection_area(const Point2* a, std::size_t na, const Point2* b, std::size_t nb, Point2* scratch) {
  if (na < 3 || nb < 3) return 0.0;
  Point2* subject = scratch;
  Point2* clipped = scratch + (na + nb);
  for (std::size_t i = 0; i < na; ++i) subject[i] = a[i];
  std::size_t n = na;
  for (std::size_t e = 0; e < nb && n > 0; ++e) {
    const Point2 p = b[e], q = b[(e + 1) % nb];
    std::size_t m = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Point2 cur = subject[i], next = subject[(i + 1) % n];
      const double dc = cross(p, q, cur), dn = cross(p, q, next);
      if (dc >= 0) clipped[m++] = cur;
      if ((dc >= 0) != (dn >= 0)) {
        const double t = dc / (dc - dn);
        clipped[m++] = {cur.x + t * (next.x - cur.x), cur.y + t * (next.y - cur.y)};
      }
    }
    n = m;
    Point2* swap = subject;
    subject = clipped, clipped = swap;
  }
  return n >= 3 ? std::fabs(polygon_area(subject, n)) : 0.0;
}

}  // namespace lasernet::detector
