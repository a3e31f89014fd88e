#include "lidar.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lasernet::sim {
namespace {

// Ray (origin o, unit direction d) against an upright cuboid standing on z = ground: the entry
// distance and the face normal's cosine with the ray, if it hits in front of the origin.
bool hit_cuboid(const double o[3], const double d[3], const Cuboid& c, double ground, double& t_hit, double& cosine) {
  const double cy = std::cos(c.yaw), sy = std::sin(c.yaw);
  // Into the cuboid's frame.
  const double ox = cy * (o[0] - c.x) + sy * (o[1] - c.y), oy = -sy * (o[0] - c.x) + cy * (o[1] - c.y),
               oz = o[2] - ground;
  const double dx = cy * d[0] + sy * d[1], dy = -sy * d[0] + cy * d[1], dz = d[2];
  const double lo[3] = {-c.length / 2, -c.width / 2, 0}, hi[3] = {c.length / 2, c.width / 2, c.height};
  const double org[3] = {ox, oy, oz}, dir[3] = {dx, dy, dz};
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  int axis = -1;
  for (int a = 0; a < 3; ++a) {
    if (std::fabs(dir[a]) < 1e-12) {
      if (org[a] < lo[a] || org[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - org[a]) / dir[a], tb = (hi[a] - org[a]) / dir[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      axis = a;
    }
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  if (axis < 0 || t0 <= 0) return false;  // the sensor is never inside a cuboid
  t_hit = t0;
  cosine = std::fabs(dir[axis]);
  return true;
}

}  // namespace

void scan(const LidarConfig& config, const Scene& scene, std::mt19937_64& rng, std::vector<detector::Point>& points,
          std::vector<std::int32_t>& hit_actor) {
  points.clear();
  hit_actor.clear();
  std::vector<double> elevations = config.elevations;
  if (elevations.empty())
    for (int i = 0; i < 64; ++i) elevations.push_back((2.0 - 26.9 * (i + 0.5) / 64.0) * M_PI / 180.0);
  const Pose& ego = scene.ego();
  const double origin[3] = {ego.x, ego.y, config.sensor_height};
  std::normal_distribution<double> noise(0.0, config.range_noise), intensity_noise(0.0, 0.03);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // Cull per ray cheaply: each cuboid's bounding circle against the ray's azimuth.
  for (int step = 0; step < config.azimuth_steps; ++step) {
    const double azimuth = 2 * M_PI * step / config.azimuth_steps - M_PI;
    const double world_azimuth = azimuth + ego.yaw;
    for (double elevation : elevations) {
      const double d[3] = {std::cos(elevation) * std::cos(world_azimuth), std::cos(elevation) * std::sin(world_azimuth),
                           std::sin(elevation)};
      double t = d[2] < 0 ? -config.sensor_height / d[2] : std::numeric_limits<double>::infinity();
      double cosine = std::fabs(d[2]), reflectivity = 0.25;
      std::int32_t actor = -1;
      auto test = [&](const Cuboid& c, std::int32_t index) {
        const double rx = c.x - origin[0], ry = c.y - origin[1];
        const double along = rx * std::cos(world_azimuth) + ry * std::sin(world_azimuth);
        const double radius = 0.5 * std::hypot(c.length, c.width);
        if (along < -radius || std::fabs(-rx * std::sin(world_azimuth) + ry * std::cos(world_azimuth)) > radius) return;
        double th, cs;
        if (hit_cuboid(origin, d, c, 0.0, th, cs) && th < t) {
          t = th;
          cosine = cs;
          reflectivity = c.reflectivity;
          actor = index;
        }
      };
      for (std::size_t a = 0; a < scene.actors().size(); ++a)
        test(scene.actors()[a].body, static_cast<std::int32_t>(a));
      for (const Cuboid& c : scene.clutter()) test(c, -1);
      if (!(t <= config.max_range)) continue;
      if (unit(rng) < config.dropout * (1.0 + t / config.max_range * 3.0)) continue;
      const double range = std::max(0.1, t + noise(rng));
      // In the sensor frame (rotate the world ray back by the ego yaw).
      points.push_back(
          {static_cast<float>(range * std::cos(elevation) * std::cos(azimuth)),
           static_cast<float>(range * std::cos(elevation) * std::sin(azimuth)),
           static_cast<float>(range * std::sin(elevation)),
           static_cast<float>(std::clamp(reflectivity * (0.4 + 0.6 * cosine) + intensity_noise(rng), 0.0, 1.0))});
      hit_actor.push_back(actor);
    }
  }
}

}  // namespace lasernet::sim
