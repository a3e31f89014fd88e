#include <gtest/gtest.h>

#include <cmath>

#include "lidar.h"
#include "scene.h"

namespace lasernet::sim {
namespace {

SceneConfig empty_scene() {
  SceneConfig c;
  c.vehicles = c.bikes = c.pedestrians = c.walls = c.poles = c.bushes = 0;
  c.ego_speed = 0;
  c.ego_turn_rate = 0;
  return c;
}

LidarConfig noiseless() {
  LidarConfig l;
  l.range_noise = 0;
  l.dropout = 0;
  l.azimuth_steps = 1000;
  return l;
}

TEST(Lidar, GroundAndABoxAreHitWhereGeometryPutsThem) {
  Scene scene(empty_scene(), 1);
  Actor car;
  car.cls = "vehicle";
  car.body = {10, 0, 0, 4, 2, 1.5, 0.6};
  scene.add_actor(car);
  std::mt19937_64 rng(1);
  std::vector<detector::Point> points;
  std::vector<std::int32_t> hit;
  scan(noiseless(), scene, rng, points, hit);
  std::size_t on_car = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& p = points[i];
    if (hit[i] == 0) {
      ++on_car;
      // On the car's surface: inside its footprint (edges included) and below its roof.
      ASSERT_GE(p.x, 8.0f - 1e-3f);
      ASSERT_LE(p.x, 12.0f + 1e-3f);
      ASSERT_LE(std::fabs(p.y), 1.0f + 1e-3f);
      ASSERT_LE(p.z, -1.73f + 1.5f + 1e-3f);
      // Seen from the sensor, the facing side is the rear face x = 8 or the roof.
      ASSERT_TRUE(std::fabs(p.x - 8.0f) < 1e-3f || std::fabs(p.z - (-1.73f + 1.5f)) < 1e-3f) << p.x << " " << p.z;
    } else {
      // Ground: exactly 1.73 m below the sensor, and never behind the car (occlusion).
      ASSERT_NEAR(p.z, -1.73f, 1e-3f);
      const bool shadowed = p.x > 12.0f && std::fabs(p.y / p.x) < 0.9f / 12.0f;
      ASSERT_FALSE(shadowed) << p.x << " " << p.y;
    }
  }
  EXPECT_GT(on_car, 50u);
}

TEST(Lidar, NoiseAndDropoutBehaveAsConfigured) {
  Scene scene(empty_scene(), 1);
  LidarConfig l = noiseless();
  std::mt19937_64 rng(2);
  std::vector<detector::Point> clean, noisy;
  std::vector<std::int32_t> hit;
  scan(l, scene, rng, clean, hit);
  l.range_noise = 0.05;
  l.dropout = 0.2;
  scan(l, scene, rng, noisy, hit);
  EXPECT_LT(noisy.size(), clean.size() * 0.85);
  double sum = 0;
  for (const auto& p : noisy) sum += (p.z + 1.73) * (p.z + 1.73);
  // Range noise on a ray reaching the ground at elevation e moves z by noise * sin(e): smaller
  // than the noise itself, but clearly there.
  EXPECT_GT(std::sqrt(sum / noisy.size()), 0.002);
  EXPECT_LT(std::sqrt(sum / noisy.size()), 0.05);
}

TEST(Scene, SameSeedSameSequenceAndTracksMoveSmoothly) {
  Scene a(SceneConfig{}, 9), b(SceneConfig{}, 9), c(SceneConfig{}, 10);
  ASSERT_EQ(a.actors().size(), b.actors().size());
  for (int s = 0; s < 10; ++s) {
    a.step(0.1);
    b.step(0.1);
  }
  for (std::size_t i = 0; i < a.actors().size(); ++i) EXPECT_EQ(a.actors()[i].body.x, b.actors()[i].body.x);
  EXPECT_NE(a.actors()[0].body.x, c.actors()[0].body.x);
  // 0.1 s steps move nothing faster than 13 m/s and turn nothing faster than 0.3 rad/s.
  Scene d(SceneConfig{}, 4);
  auto before = d.actors();
  d.step(0.1);
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_LE(std::hypot(d.actors()[i].body.x - before[i].body.x, d.actors()[i].body.y - before[i].body.y), 1.5);
    EXPECT_LE(std::fabs(d.actors()[i].body.yaw - before[i].body.yaw), 0.031);
  }
}

}  // namespace
}  // namespace lasernet::sim
