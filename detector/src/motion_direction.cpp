#include "lasernet/detector/motion_direction.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

struct Covariance {
  double xx = 0, xy = 0, yy = 0;
  Covariance operator+(const Covariance& o) const { return {xx + o.xx, xy + o.xy, yy + o.yy}; }
  Covariance scaled(double k) const { return {xx * k, xy * k, yy * k}; }
  // d^T C^-1 d, or infinity where C is singular.
  double mahalanobis_squared(double dx, double dy) const {
    const double det = xx * yy - xy * xy;
    if (!(det > 0)) return INFINITY;
    return (yy * dx * dx - 2 * xy * dx * dy + xx * dy * dy) / det;
  }
  // u^T C u.
  double along(double ux, double uy) const { return xx * ux * ux + 2 * xy * ux * uy + yy * uy * uy; }
};

// The probability that a Gaussian of mean `projection` and variance `variance` is positive: that a
// motion measured as `projection` along a heading went forwards along it.
double forward_probability(double projection, double variance) {
  if (!(variance > 0)) return projection > 0 ? 1.0 : 0.5;
  return 0.5 * std::erfc(-projection / std::sqrt(2.0 * variance));
}

// Far above float rounding of a cosine, far below any alignment a real motion gives.
constexpr double kAlignmentMargin = 1e-6;

bool allows_quarter_turns(const MotionDirectionConfig& config, std::int32_t cls) {
  return std::find(config.quarter_turn_classes.begin(), config.quarter_turn_classes.end(), cls) !=
         config.quarter_turn_classes.end();
}

}  // namespace

std::vector<std::int32_t> quarter_turn_classes_named(const std::vector<std::string>& class_names,
                                                     const std::vector<std::string>& names) {
  std::vector<std::int32_t> classes;
  for (std::size_t c = 0; c < class_names.size(); ++c)
    if (std::find(names.begin(), names.end(), class_names[c]) != names.end())
      classes.push_back(static_cast<std::int32_t>(c));
  return classes;
}

MotionDirectionConfig motion_direction_config(const std::vector<std::string>& class_names) {
  MotionDirectionConfig config;
  config.quarter_turn_classes = quarter_turn_classes_named(class_names);
  return config;
}

bool face_along(Detection& d, double forward_x, double forward_y, bool quarter_turns) {
  int best = 0;
  double best_alignment = -INFINITY;
  for (int rotation = 0; rotation < 4; rotation += quarter_turns ? 1 : 2) {
    const double heading = box_from_corners(rotate_corner_list(d.corners, rotation)).heading;
    const double alignment = std::cos(heading) * forward_x + std::sin(heading) * forward_y;
    // A turn must bring the heading nearer by more than rounding: an object moving across its
    // heading (a half turn's alignment equal to the present one's) keeps its listing.
    if (alignment > best_alignment + kAlignmentMargin) best_alignment = alignment, best = rotation;
  }
  if (best == 0) return false;
  d.corners = rotate_corner_list(d.corners, best);
  // Corner c is now the old corner (c + best) % 4; a quarter turn swaps what is along the heading
  // and what is across it.
  std::array<float, 8> scales;
  for (int c = 0; c < 4; ++c) {
    const int from = (c + best) % 4;
    const bool swap = best % 2 == 1;
    scales[2 * c] = d.corner_scales[2 * from + (swap ? 1 : 0)];
    scales[2 * c + 1] = d.corner_scales[2 * from + (swap ? 0 : 1)];
  }
  d.corner_scales = scales;
  d.box = box_from_corners(d.corners);
  d.covariance = box_covariance(d.corners, d.corner_scales);
  return true;
}

MotionDirection::MotionDirection(const MotionDirectionConfig& config) : config_(config) {}

void MotionDirection::reset() {
  tracks_.clear();
  started_ = false;
}

void MotionDirection::update(Track& t, const WorldCentre& w, double time) const {
  const double dt = time - t.last_time;
  if (dt > 0) {
    t.vx = (w.x - t.x) / dt, t.vy = (w.y - t.y) / dt;
    const double k = 1.0 / (dt * dt);
    t.vxx = (t.xx + w.xx) * k, t.vxy = (t.xy + w.xy) * k, t.vyy = (t.yy + w.yy) * k;
    t.has_velocity = true;
  }
  t.x = w.x, t.y = w.y;
  t.xx = w.xx, t.xy = w.xy, t.yy = w.yy;
  t.last_time = time;

  // The displacement from the anchor decides: over the longest baseline the track has, one box
  // that jumps (a part of the object newly seen) sways it least. The velocity over the last gap
  // only predicts where the track goes next.
  const Covariance displacement{t.xx + t.anchor_xx, t.xy + t.anchor_xy, t.yy + t.anchor_yy};
  const double dx = t.x - t.anchor_x, dy = t.y - t.anchor_y;
  const double score = displacement.mahalanobis_squared(dx, dy);
  if (std::isfinite(score) && score > config_.significance * config_.significance) {
    const double n = std::hypot(dx, dy);
    t.forward_x = dx / n, t.forward_y = dy / n;
    t.motion_x = dx, t.motion_y = dy;
    t.motion_xx = displacement.xx, t.motion_xy = displacement.xy, t.motion_yy = displacement.yy;
    t.has_direction = true;
  }
  if (t.has_direction && time - t.anchor_time > config_.anchor_age) {
    t.anchor_x = t.x, t.anchor_y = t.y;
    t.anchor_xx = t.xx, t.anchor_xy = t.xy, t.anchor_yy = t.yy;
    t.anchor_time = time;
  }
}

std::size_t MotionDirection::apply(std::vector<Detection>& detections, const SensorPose& sensor, double time) {
  if (started_ && time < last_time_) reset();
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const Track& t) { return time - t.last_time > config_.max_gap; }),
                tracks_.end());
  const double cos_yaw = std::cos(sensor.yaw), sin_yaw = std::sin(sensor.yaw);
  centres_.resize(detections.size());
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const Detection& d = detections[i];
    const double x = d.box.center_x, y = d.box.center_y;
    const double sxx = d.covariance[kBoxCenterX * kBoxParameters + kBoxCenterX];
    const double sxy = d.covariance[kBoxCenterX * kBoxParameters + kBoxCenterY];
    const double syy = d.covariance[kBoxCenterY * kBoxParameters + kBoxCenterY];
    WorldCentre& w = centres_[i];
    w.x = sensor.x + cos_yaw * x - sin_yaw * y;
    w.y = sensor.y + sin_yaw * x + cos_yaw * y;
    // R S R^T.
    w.xx = cos_yaw * cos_yaw * sxx - 2 * cos_yaw * sin_yaw * sxy + sin_yaw * sin_yaw * syy;
    w.xy = cos_yaw * sin_yaw * (sxx - syy) + (cos_yaw * cos_yaw - sin_yaw * sin_yaw) * sxy;
    w.yy = sin_yaw * sin_yaw * sxx + 2 * cos_yaw * sin_yaw * sxy + cos_yaw * cos_yaw * syy;
    const double jump = config_.box_jump * d.box.length;
    w.xx += jump * jump, w.yy += jump * jump;
  }

  // Every pair of a track and a detection of its class within the gate, nearest first.
  pairs_.clear();
  for (std::size_t t = 0; t < tracks_.size(); ++t) {
    const Track& track = tracks_[t];
    const double dt = time - track.last_time;
    Covariance prediction{track.xx, track.xy, track.yy};
    double px = track.x, py = track.y;
    if (track.has_velocity) {
      px += track.vx * dt, py += track.vy * dt;
      const double spread = config_.acceleration * dt * dt;
      prediction = prediction + Covariance{track.vxx, track.vxy, track.vyy}.scaled(dt * dt) +
                   Covariance{spread * spread, 0, spread * spread};
    } else {
      // Anywhere within max_speed * dt: that reach at the gate's distance.
      const double reach = config_.max_speed * dt / config_.gate;
      prediction = prediction + Covariance{reach * reach, 0, reach * reach};
    }
    for (std::size_t i = 0; i < detections.size(); ++i) {
      if (detections[i].cls != track.cls) continue;
      const WorldCentre& w = centres_[i];
      const double d2 = (prediction + Covariance{w.xx, w.xy, w.yy}).mahalanobis_squared(w.x - px, w.y - py);
      if (d2 <= config_.gate * config_.gate) pairs_.push_back({d2, t, i});
    }
  }
  std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
    return a.distance != b.distance ? a.distance < b.distance
                                    : (a.track != b.track ? a.track < b.track : a.detection < b.detection);
  });
  track_of_.assign(detections.size(), -1);
  track_taken_.assign(tracks_.size(), 0);
  for (const Pair& p : pairs_) {
    if (track_taken_[p.track] || track_of_[p.detection] >= 0) continue;
    track_taken_[p.track] = 1;
    track_of_[p.detection] = static_cast<std::int32_t>(p.track);
  }

  for (std::size_t i = 0; i < detections.size(); ++i) {
    const WorldCentre& w = centres_[i];
    if (track_of_[i] >= 0) {
      update(tracks_[static_cast<std::size_t>(track_of_[i])], w, time);
      continue;
    }
    Track t;
    t.id = next_id_++;
    t.cls = detections[i].cls;
    t.x = t.anchor_x = w.x, t.y = t.anchor_y = w.y;
    t.xx = t.anchor_xx = w.xx, t.xy = t.anchor_xy = w.xy, t.yy = t.anchor_yy = w.yy;
    t.last_time = t.anchor_time = time;
    track_of_[i] = static_cast<std::int32_t>(tracks_.size());
    tracks_.push_back(t);
  }

  std::size_t turned = 0;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    Detection& d = detections[i];
    const Track& t = tracks_[static_cast<std::size_t>(track_of_[i])];
    d.track = t.id;
    d.direction_probability = 0.5f;
    if (!t.has_direction) continue;
    // The world's forward in the sensor frame.
    const double fx = cos_yaw * t.forward_x + sin_yaw * t.forward_y;
    const double fy = -sin_yaw * t.forward_x + cos_yaw * t.forward_y;
    if (face_along(d, fx, fy, allows_quarter_turns(config_, d.cls))) ++turned;
    const double hx = std::cos(d.box.heading + sensor.yaw), hy = std::sin(d.box.heading + sensor.yaw);
    const Covariance motion{t.motion_xx, t.motion_xy, t.motion_yy};
    d.direction_probability =
        static_cast<float>(forward_probability(hx * t.motion_x + hy * t.motion_y, motion.along(hx, hy)));
  }
  last_time_ = time;
  started_ = true;
  return turned;
}

std::size_t orient_sequence(std::vector<std::vector<Detection>>& sweeps, const std::vector<SensorPose>& poses,
                            const std::vector<double>& times, const MotionDirectionConfig& config) {
  if (poses.size() != sweeps.size() || times.size() != sweeps.size())
    throw std::invalid_argument("orient_sequence: " + std::to_string(sweeps.size()) + " sweeps but " +
                                std::to_string(poses.size()) + " poses and " + std::to_string(times.size()) +
                                " times; each sweep needs its own");
  MotionDirection motion(config);
  std::size_t turned = 0;
  // Each track's last decision: the world heading of its detection then, and its probability.
  struct Decision {
    double forward_x, forward_y;
    float probability;
  };
  std::unordered_map<std::int64_t, Decision> last_decision;
  for (std::size_t s = 0; s < sweeps.size(); ++s) {
    turned += motion.apply(sweeps[s], poses[s], times[s]);
    for (const Detection& d : sweeps[s])
      if (d.direction_probability > 0.5f) {
        const double heading = d.box.heading + poses[s].yaw;
        last_decision[d.track] = {std::cos(heading), std::sin(heading), d.direction_probability};
      }
  }
  for (std::size_t s = 0; s < sweeps.size(); ++s) {
    const double c = std::cos(poses[s].yaw), sn = std::sin(poses[s].yaw);
    for (Detection& d : sweeps[s]) {
      if (d.direction_probability > 0.5f) continue;
      const auto it = last_decision.find(d.track);
      if (it == last_decision.end()) continue;
      const Decision& decision = it->second;
      const double fx = c * decision.forward_x + sn * decision.forward_y;
      const double fy = -sn * decision.forward_x + c * decision.forward_y;
      if (face_along(d, fx, fy, allows_quarter_turns(config, d.cls))) ++turned;
      d.direction_probability = decision.probability;
    }
  }
  return turned;
}

std::vector<PosedSweep> parse_sensor_poses(const std::string& text, const std::string& source, double sweep_period) {
  std::vector<PosedSweep> poses;
  std::istringstream lines(text);
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    const std::string where = source + ":" + std::to_string(number) + ": ";
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream fields(line);
    std::vector<std::string> words;
    for (std::string word; fields >> word;) words.push_back(word);
    if (words.empty()) continue;
    if (words.size() != 4 && words.size() != 5)
      throw model_io::FormatError(where + "expected INDEX X Y YAW [TIME], found " + std::to_string(words.size()) +
                                  " fields");
    static const char* const kNames[] = {"INDEX", "X", "Y", "YAW", "TIME"};
    double values[5] = {};
    for (std::size_t f = 0; f < words.size(); ++f) {
      char* end = nullptr;
      values[f] = std::strtod(words[f].c_str(), &end);
      if (end == words[f].c_str() || *end != '\0' || !std::isfinite(values[f]))
        throw model_io::FormatError(where + kNames[f] + " '" + words[f] + "' is not a finite number");
    }
    PosedSweep p;
    if (values[0] < 0 || values[0] > 1e15 || values[0] != std::floor(values[0]))
      throw model_io::FormatError(where + "INDEX '" + words[0] + "' is not a whole number from 0");
    p.index = static_cast<std::int64_t>(values[0]);
    p.pose = {values[1], values[2], values[3]};
    p.time = words.size() == 5 ? values[4] : static_cast<double>(p.index) * sweep_period;
    if (!poses.empty() && p.index <= poses.back().index)
      throw model_io::FormatError(where + "index " + std::to_string(p.index) + " after " +
                                  std::to_string(poses.back().index) + ": indices must increase");
    if (!poses.empty() && !(p.time > poses.back().time))
      throw model_io::FormatError(where + "time " + std::to_string(p.time) + " s is not after the previous line's " +
                                  std::to_string(poses.back().time) + " s");
    poses.push_back(p);
  }
  if (poses.empty()) throw model_io::FormatError(source + ": no poses (expected lines INDEX X Y YAW [TIME])");
  return poses;
}

std::vector<PosedSweep> read_sensor_poses(const std::string& path, double sweep_period) {
  return parse_sensor_poses(model_io::read_text_file(path), path, sweep_period);
}

}  // namespace lasernet::detector
