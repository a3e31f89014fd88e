#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "lasernet/detector/range_image.h"
#include "scene.h"

namespace lasernet::sim {

struct LidarConfig {
  std::vector<double> elevations;  // radians, one per laser; empty: 64 evenly from +2 to -24.9 deg
  int azimuth_steps = 2000;        // per revolution (an HDL-64E at 10 Hz gives about 4000)
  double sensor_height = 1.73;     // above the ground, metres
  double max_range = 120.0;
  double range_noise = 0.02;  // Gaussian sigma, metres
  double dropout = 0.05;      // base probability of a lost return, growing with range
};

// One revolution of a spinning LiDAR at `ego`: every ray stops at the nearest cuboid or the ground
// (occlusion comes from that), returns with Gaussian range noise, may drop out, and gets an
// intensity from the surface's reflectivity and the incidence angle. Points are in the sensor frame
// (x forward, y left, z up); `hit_actor` gives, per point, the actor index it hit or -1.
void scan(const LidarConfig& config, const Scene& scene, std::mt19937_64& rng, std::vector<detector::Point>& points,
          std::vector<std::int32_t>& hit_actor);

}  // namespace lasernet::sim
