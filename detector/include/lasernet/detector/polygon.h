#pragma once

#include <cstddef>

namespace lasernet::detector {

struct Point2 {
  double x, y;
};

// Signed area: positive when the polygon runs counter-clockwise.
double polygon_area(const Point2* polygon, std::size_t count);

// Points of scratch space convex_intersection_area needs: clipping an na-gon by an nb-gon leaves
// at most na + nb vertices, and the clipper alternates between two such buffers.
constexpr std::size_t clip_scratch_points(std::size_t na, std::size_t nb) { return 2 * (na + nb); }

// Area of the intersection of two convex counter-clockwise polygons: Sutherland-Hodgman clipping
// of `a` by each edge of `b`. Allocates nothing, so NMS can call it per box pair on the hot path;
// `scratch` holds clip_scratch_points(na, nb) points. 0 when either has fewer than 3 vertices.
double convex_intersection_area(const Point2* a, std::size_t na, const Point2* b, std::size_t nb, Point2* scratch);

}  // namespace lasernet::detector
