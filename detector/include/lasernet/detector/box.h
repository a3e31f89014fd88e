#pragma once

#include <array>

namespace lasernet::detector {

// A bird's-eye-view box in the sensor frame (x forward, y left, z up). Its corners are
// centre + 1/2 R(heading) [(l, w), (l, -w), (-l, -w), (-l, w)]: front-left, front-right, rear-right,
// rear-left, which runs clockwise seen from above.
struct Box {
  float center_x = 0, center_y = 0;
  float heading = 0;  // radians, counter-clockwise from +x
  float length = 0, width = 0;
};

using Corners = std::array<float, 8>;  // x0 y0 x1 y1 x2 y2 x3 y3

Corners box_corners(const Box& box);
// The box whose corners these are (centre = their mean, heading from rear to front, length and
// width from the edges); exact for the corners of a rectangle.
Box box_from_corners(const Corners& corners);
// Area of the intersection of two boxes (convex polygon clipping), and intersection over union.
float intersection_area(const Corners& a, const Corners& b);
float box_iou(const Corners& a, const Corners& b);

}  // namespace lasernet::detector
