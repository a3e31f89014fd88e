#include "scene.h"

#include <algorithm>
#include <cmath>

namespace lasernet::sim {
namespace {

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

}  // namespace

Scene::Scene(const SceneConfig& config, std::uint64_t seed) : config_(config), rng_(seed) {
  struct Kind {
    const char* cls;
    int count;
    double length[2], width[2], height[2], speed[2], reflectivity;
  };
  // Size ranges of KITTI-like cars, cyclists and pedestrians (metres) and typical speeds (m/s).
  const Kind kinds[] = {{"vehicle", config.vehicles, {3.8, 5.0}, {1.6, 2.0}, {1.4, 1.8}, {0.0, 12.0}, 0.6},
                        {"bike", config.bikes, {1.6, 1.9}, {0.5, 0.8}, {1.6, 1.9}, {2.0, 6.0}, 0.4},
                        {"pedestrian", config.pedestrians, {0.5, 0.9}, {0.5, 0.9}, {1.5, 1.9}, {0.0, 1.6}, 0.3}};
  std::int32_t track = 0;
  for (const Kind& k : kinds)
    for (int i = 0; i < k.count; ++i) {
      for (int attempt = 0; attempt < 50; ++attempt) {
        Actor a;
        a.cls = k.cls;
        a.body = {uniform(rng_, 4.0, config.area),
                  uniform(rng_, -config.area * 0.6, config.area * 0.6),
                  uniform(rng_, -M_PI, M_PI),
                  uniform(rng_, k.length[0], k.length[1]),
                  uniform(rng_, k.width[0], k.width[1]),
                  uniform(rng_, k.height[0], k.height[1]),
                  k.reflectivity};
        if (std::string(k.cls) == "vehicle")
          a.body.yaw = (uniform(rng_, 0, 1) < 0.5 ? 0.0 : M_PI) + uniform(rng_, -0.3, 0.3);
        a.speed = uniform(rng_, k.speed[0], k.speed[1]);
        a.turn_rate = uniform(rng_, -0.1, 0.1);
        if (!free(a.body)) continue;
        a.track = track++;
        actors_.push_back(a);
        break;
      }
    }
  auto add_clutter = [&](Cuboid c) {
    if (free(c)) clutter_.push_back(c);
  };
  for (int i = 0; i < config.walls; ++i) {
    const double side = i % 2 ? 1.0 : -1.0;
    add_clutter({uniform(rng_, 0, config.area), side * uniform(rng_, 14, 25), uniform(rng_, -0.1, 0.1),
                 uniform(rng_, 10, 30), 0.4, uniform(rng_, 2.5, 6.0), 0.8});
  }
  for (int i = 0; i < config.poles; ++i)
    add_clutter({uniform(rng_, 2, config.area), (i % 2 ? 1 : -1) * uniform(rng_, 8, 13), 0, 0.25, 0.25,
                 uniform(rng_, 3, 7), 0.7});
  for (int i = 0; i < config.bushes; ++i) {
    // A bush: a few overlapping small boxes at random heights and turns, a crude irregular shape.
    const double cx = uniform(rng_, 3, config.area), cy = (i % 2 ? 1 : -1) * uniform(rng_, 9, 16);
    for (int j = 0; j < 4; ++j)
      clutter_.push_back({cx + uniform(rng_, -0.8, 0.8), cy + uniform(rng_, -0.8, 0.8), uniform(rng_, -M_PI, M_PI),
                          uniform(rng_, 0.5, 1.4), uniform(rng_, 0.5, 1.4), uniform(rng_, 0.4, 1.5), 0.2});
  }
}

bool Scene::free(const Cuboid& c) const {
  // Conservative: circles around the footprints must not meet, nor reach the ego vehicle.
  const double r = 0.5 * std::hypot(c.length, c.width);
  if (std::hypot(c.x - ego_.x, c.y - ego_.y) < r + 4.0) return false;
  auto clear = [&](const Cuboid& o) {
    return std::hypot(c.x - o.x, c.y - o.y) > r + 0.5 * std::hypot(o.length, o.width) + 0.3;
  };
  for (const Actor& a : actors_)
    if (!clear(a.body)) return false;
  for (const Cuboid& o : clutter_)
    if (!clear(o)) return false;
  return true;
}

void Scene::step(double dt) {
  std::normal_distribution<double> jitter(0.0, 1.0);
  for (Actor& a : actors_) {
    // Smooth tracks: speed and turn rate drift slowly (bounded), the body follows its heading.
    a.speed = std::max(0.0, a.speed + 0.3 * dt * jitter(rng_));
    a.turn_rate = std::clamp(a.turn_rate + 0.05 * dt * jitter(rng_), -0.3, 0.3);
    a.body.yaw += a.turn_rate * dt;
    a.body.x += a.speed * std::cos(a.body.yaw) * dt;
    a.body.y += a.speed * std::sin(a.body.yaw) * dt;
  }
  ego_.yaw += config_.ego_turn_rate * dt;
  ego_.x += config_.ego_speed * std::cos(ego_.yaw) * dt;
  ego_.y += config_.ego_speed * std::sin(ego_.yaw) * dt;
}

}  // namespace lasernet::sim
