#pragma once

#include <cmath>
#include <vector>

#include "lasernet/detector/range_image.h"

namespace lasernet::detector::testing {

// An HDL-64E-like sweep without a simulator: 64 lasers evenly from +2 to -24.9 degrees, a full
// turn in `azimuth_steps`, each ray ending on the ground 1.73 m below the sensor or on one of a few
// upright boxes standing on it (cars at 10 to 30 m), or lost past 120 m. Ray-box hits are exact.
inline std::vector<Point> synthetic_sweep(int azimuth_steps = 2000) {
  struct Obstacle {
    double cx, cy, half_l, half_w, top;
  };
  const Obstacle obstacles[] = {
      {12, 3, 2.2, 0.9, 0.0}, {20, -4, 2.3, 1.0, -0.1}, {30, 8, 2.0, 0.9, 0.1}, {8, -8, 0.3, 0.3, 0.1}};
  const double sensor_height = 1.73, deg = M_PI / 180.0;
  std::vector<Point> points;
  for (int laser = 0; laser < 64; ++laser) {
    const double elevation = (2.0 - 26.9 * (laser + 0.5) / 64.0) * deg;
    for (int step = 0; step < azimuth_steps; ++step) {
      const double azimuth = 2 * M_PI * step / azimuth_steps - M_PI;
      const double dx = std::cos(elevation) * std::cos(azimuth), dy = std::cos(elevation) * std::sin(azimuth),
                   dz = std::sin(elevation);
      double t = dz < 0 ? -sensor_height / dz : 1e9;
      for (const Obstacle& o : obstacles) {
        // Slab intersection with the box [cx +- half_l] x [cy +- half_w] x [-sensor_height, top].
        double t0 = 0, t1 = 1e9;
        const double lo[3] = {o.cx - o.half_l, o.cy - o.half_w, -sensor_height},
                     hi[3] = {o.cx + o.half_l, o.cy + o.half_w, o.top};
        const double d[3] = {dx, dy, dz};
        bool hit = true;
        for (int a = 0; a < 3 && hit; ++a) {
          if (std::fabs(d[a]) < 1e-12) {
            hit = lo[a] <= 0 && 0 <= hi[a];
            continue;
          }
          double ta = lo[a] / d[a], tb = hi[a] / d[a];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
          hit = t0 <= t1;
        }
        if (hit && t0 > 0 && t0 < t) t = t0;
      }
      if (t > 120) continue;
      points.push_back({static_cast<float>(t * dx), static_cast<float>(t * dy), static_cast<float>(t * dz),
                        static_cast<float>(0.1 + 0.3 * ((laser + step) % 3))});
    }
  }
  return points;
}

}  // namespace lasernet::detector::testing
