#include "lasernet/detector/box.h"

#include <gtest/gtest.h>

#include <cmath>

namespace lasernet::detector {
namespace {

TEST(Box, CornersOfAHandPlacedBox) {
  // Centre (1, 2), facing +y, 4 long and 2 wide: by hand, front-left (0, 4), front-right (2, 4),
  // rear-right (2, 0), rear-left (0, 0).
  const Corners c = box_corners({1.0f, 2.0f, static_cast<float>(M_PI / 2), 4.0f, 2.0f});
  const float expected[8] = {0, 4, 2, 4, 2, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(c[i], expected[i], 1e-6f) << i;
  const Box back = box_from_corners(c);
  EXPECT_NEAR(back.center_x, 1.0f, 1e-6f);
  EXPECT_NEAR(back.center_y, 2.0f, 1e-6f);
  EXPECT_NEAR(back.heading, M_PI / 2, 1e-6);
  EXPECT_NEAR(back.length, 4.0f, 1e-6f);
  EXPECT_NEAR(back.width, 2.0f, 1e-6f);
}

TEST(Box, IouOfKnownConfigurations) {
  const Corners a = box_corners({0, 0, 0, 2, 2});
  EXPECT_NEAR(box_iou(a, a), 1.0f, 1e-6f);
  EXPECT_EQ(box_iou(a, box_corners({5, 0, 0, 2, 2})), 0.0f);
  // Shifted by half its size: intersection 1 x 2 = 2, union 4 + 4 - 2 = 6.
  EXPECT_NEAR(box_iou(a, box_corners({1, 0, 0, 2, 2})), 1.0f / 3.0f, 1e-6f);
  // A square and itself turned 45 degrees meet in a regular octagon of area 2 (sqrt 2 - 1) s^2,
  // so IoU = 2 (sqrt 2 - 1) / (2 - 2 (sqrt 2 - 1)) = 1 / sqrt 2.
  EXPECT_NEAR(box_iou(a, box_corners({0, 0, static_cast<float>(M_PI / 4), 2, 2})), 1.0 / std::sqrt(2.0), 1e-5);
  // Nested: a 1 x 1 turned 0.7 rad reaches 0.705 from its centre, so at (0.2, -0.2) it lies inside
  // the 2 x 2 and covers a quarter of it.
  EXPECT_NEAR(box_iou(a, box_corners({0.2f, -0.2f, 0.7f, 1, 1})), 0.25f, 1e-6f);
  // A 180-degree turn is the same rectangle.
  EXPECT_NEAR(box_iou(box_corners({3, 1, 0.3f, 4, 2}), box_corners({3, 1, 0.3f + static_cast<float>(M_PI), 4, 2})),
              1.0f, 1e-5f);
  EXPECT_EQ(box_iou(a, box_corners({0, 0, 0, 0, 0})), 0.0f);
}

TEST(Box, CornerListsOfOneRectangleFromEachStartingCorner) {
  // Hand-placed: centre (1, 2), facing +y, 4 x 2 lists (0, 4), (2, 4), (2, 0), (0, 0). Turned
  // -90 deg with length and width swapped (facing +x, 2 x 4) it is the same rectangle listed from
  // front-right: (2, 4), (2, 0), (0, 0), (0, 4).
  const Corners a = box_corners({1.0f, 2.0f, static_cast<float>(M_PI / 2), 4.0f, 2.0f});
  const Corners quarter = box_corners({1.0f, 2.0f, 0.0f, 2.0f, 4.0f});
  const float expected_quarter[8] = {2, 4, 2, 0, 0, 0, 0, 4};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(quarter[i], expected_quarter[i], 1e-6f) << i;
  const Corners rotated = rotate_corner_list(a, 1);
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(rotated[i], quarter[i], 1e-6f) << i;
  EXPECT_EQ(closest_corner_rotation(a, a), 0);
  EXPECT_EQ(closest_corner_rotation(a, quarter), 3);  // quarter's corner (c + 3) % 4 is a's corner c
  EXPECT_EQ(closest_corner_rotation(quarter, a), 1);
  EXPECT_EQ(closest_corner_rotation(a, box_corners({1.0f, 2.0f, static_cast<float>(-M_PI / 2), 4.0f, 2.0f})), 2);
  // Long side first: the 2 x 4 listing becomes 4 x 2 again, the same polygon.
  const Box canonical = box_from_corners(long_side_first(quarter));
  EXPECT_NEAR(canonical.length, 4.0f, 1e-6f);
  EXPECT_NEAR(canonical.width, 2.0f, 1e-6f);
  EXPECT_NEAR(box_iou(long_side_first(quarter), a), 1.0f, 1e-5f);
  const Corners kept = long_side_first(a);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(kept[i], a[i]) << i;
}

}  // namespace
}  // namespace lasernet::detector
