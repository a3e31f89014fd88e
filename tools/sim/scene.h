#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace lasernet::sim {

// An upright box standing on the ground, in the global frame.
struct Cuboid {
  double x = 0, y = 0, yaw = 0;
  double length = 0, width = 0, height = 0;
  double reflectivity = 0.5;
};

// A moving object: its class, size and a smooth track (speed and turn rate change slowly).
struct Actor {
  std::int32_t track = 0;
  std::string cls;  // vehicle, bike, pedestrian
  Cuboid body;
  double speed = 0, turn_rate = 0;
};

struct Pose {
  double x = 0, y = 0, yaw = 0;
};

struct SceneConfig {
  int vehicles = 12, bikes = 4, pedestrians = 6;
  int walls = 6, poles = 20, bushes = 15;
  double area = 70.0;  // objects start within this many metres ahead and to the sides
  double ego_speed = 8.0;
  double ego_turn_rate = 0.02;
};

// A procedurally generated street: actors with realistic class sizes placed ahead of and around
// the ego vehicle without overlapping, plus static clutter (walls, poles, bushes made of a few
// small boxes each). Deterministic for a seed.
class Scene {
 public:
  Scene(const SceneConfig& config, std::uint64_t seed);
  // Hand-built scenes (tests): objects placed as given.
  void add_actor(const Actor& actor) { actors_.push_back(actor); }
  void add_clutter(const Cuboid& cuboid) { clutter_.push_back(cuboid); }
  // Advances every actor and the ego vehicle by dt seconds.
  void step(double dt);
  const std::vector<Actor>& actors() const { return actors_; }
  const std::vector<Cuboid>& clutter() const { return clutter_; }
  const Pose& ego() const { return ego_; }

 private:
  bool free(const Cuboid& c) const;
  SceneConfig config_;
  std::mt19937_64 rng_;
  std::vector<Actor> actors_;
  std::vector<Cuboid> clutter_;
  Pose ego_;
};

}  // namespace lasernet::sim
