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
// A rectangle's corner list may start at any of its corners: a box and the box turned by 90 deg
// with length and width swapped are one rectangle. The rotation r in 0..3 that pairs corner
// (c + r) % 4 of `other` with corner c of `reference` at the least summed distance.
int closest_corner_rotation(const Corners& reference, const Corners& other);
// `corners` listed from corner (c + rotation) % 4.
Corners rotate_corner_list(const Corners& corners, int rotation);
// The same rectangle listed so that its length (rear to front) is at least its width.
Corners long_side_first(const Corners& corners);
// Area of the intersection of two boxes (convex polygon clipping), and intersection over union.
float intersection_area(const Corners& a, const Corners& b);
float box_iou(const Corners& a, const Corners& b);

}  // namespace lasernet::detector
