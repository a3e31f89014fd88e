#include "lasernet/detector/polygon.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace lasernet::detector {
namespace {

double cross(Point2 o, Point2 a, Point2 b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

bool inside_convex(const std::vector<Point2>& poly, Point2 p) {
  for (std::size_t i = 0; i < poly.size(); ++i) {
    if (cross(poly[i], poly[(i + 1) % poly.size()], p) < -1e-12) return false;
  }
  return true;
}

// A random convex counter-clockwise polygon: points of an ellipse at sorted random angles.
std::vector<Point2> random_convex(std::mt19937& rng, std::size_t n) {
  std::uniform_real_distribution<double> angle(0.0, 2 * M_PI), radius(0.5, 2.0), offset(-1.0, 1.0);
  std::vector<double> t(n);
  for (double& a : t) a = angle(rng);
  std::sort(t.begin(), t.end());
  const double rx = radius(rng), ry = radius(rng), cx = offset(rng), cy = offset(rng);
  std::vector<Point2> poly;
  for (double a : t) poly.push_back({cx + rx * std::cos(a), cy + ry * std::sin(a)});
  return poly;
}

// The brute-force twin: the intersection of two convex polygons is the convex hull of the
// vertices of each inside the other and of every crossing of their edges.
double brute_force_intersection(const std::vector<Point2>& a, const std::vector<Point2>& b) {
  std::vector<Point2> points;
  for (const Point2& p : a)
    if (inside_convex(b, p)) points.push_back(p);
  for (const Point2& p : b)
    if (inside_convex(a, p)) points.push_back(p);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) {
      const Point2 p = a[i], r = {a[(i + 1) % a.size()].x - p.x, a[(i + 1) % a.size()].y - p.y};
      const Point2 q = b[j], s = {b[(j + 1) % b.size()].x - q.x, b[(j + 1) % b.size()].y - q.y};
      const double denom = r.x * s.y - r.y * s.x;
      if (std::fabs(denom) < 1e-15) continue;
      const double t = ((q.x - p.x) * s.y - (q.y - p.y) * s.x) / denom;
      const double u = ((q.x - p.x) * r.y - (q.y - p.y) * r.x) / denom;
      if (t >= 0 && t <= 1 && u >= 0 && u <= 1) points.push_back({p.x + t * r.x, p.y + t * r.y});
    }
  }
  if (points.size() < 3) return 0.0;
  // Order around the centroid; the points are the vertices of a convex polygon.
  Point2 c{0, 0};
  for (const Point2& p : points) c.x += p.x / points.size(), c.y += p.y / points.size();
  std::sort(points.begin(), points.end(),
            [c](Point2 p, Point2 q) { return std::atan2(p.y - c.y, p.x - c.x) < std::atan2(q.y - c.y, q.x - c.x); });
  return std::fabs(polygon_area(points.data(), points.size()));
}

TEST(Polygon, AreaIsSignedByOrientation) {
  const std::vector<Point2> square = {{0, 0}, {2, 0}, {2, 3}, {0, 3}};
  EXPECT_DOUBLE_EQ(polygon_area(square.data(), 4), 6.0);
  const std::vector<Point2> clockwise(square.rbegin(), square.rend());
  EXPECT_DOUBLE_EQ(polygon_area(clockwise.data(), 4), -6.0);
}

TEST(Polygon, IntersectionMatchesBruteForceOnRandomConvexPolygons) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<std::size_t> sides(3, 12);
  int overlapping = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const std::vector<Point2> a = random_convex(rng, sides(rng)), b = random_convex(rng, sides(rng));
    std::vector<Point2> scratch(clip_scratch_points(a.size(), b.size()));
    const double got = convex_intersection_area(a.data(), a.size(), b.data(), b.size(), scratch.data());
    const double expected = brute_force_intersection(a, b);
    // Both are exact up to rounding of O(10) operations on coordinates of size 3: 1e-9 leaves a
    // wide margin over double rounding and is far below any wrong vertex's area.
    EXPECT_NEAR(got, expected, 1e-9) << "trial " << trial;
    overlapping += expected > 0;
  }
  EXPECT_GT(overlapping, 100);  // the test must exercise real overlaps, not only disjoint pairs
}

TEST(Polygon, DegeneratePolygonsIntersectNothing) {
  const std::vector<Point2> square = {{0, 0}, {1, 0}, {1, 1}, {0, 1}}, segment = {{0, 0}, {1, 1}};
  Point2 scratch[clip_scratch_points(4, 2)];
  EXPECT_EQ(convex_intersection_area(square.data(), 4, segment.data(), 2, scratch), 0.0);
  EXPECT_EQ(convex_intersection_area(segment.data(), 2, square.data(), 4, scratch), 0.0);
}

}  // namespace
}  // namespace lasernet::detector
