#pragma once
// Which way a box faces, from how it moves. A box regressed from one sweep is right only up to a
// half turn where the sweep cannot tell front from back (a symmetric object such as the
// simulator's cuboids, a symmetric corner loss), and up to a quarter turn where it cannot tell the
// long side either (a pedestrian). Objects move forwards, so across a sequence of sweeps the
// displacement decides. MotionDirection follows the detections from sweep to sweep in a fixed
// (world) frame given the sensor's pose: each detection joins the nearest track of its class whose
// constant-velocity prediction lies within a gate built from both covariances and the track's speed
// uncertainty. Once a track's displacement from an anchor (its first centre, moving up as the
// track ages) exceeds `significance` standard deviations, its direction is that displacement's, and every
// detection of the track is listed to face along it: turned by a half turn where it pointed against
// it, or by a quarter turn for the classes allowed one. A track keeps its direction through the
// sweeps it stands still (docs/uncertainty.md, "Direction").

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/detector/postprocess.h"

namespace lasernet::detector {

// The sensor in a fixed frame: position (m) and yaw (rad), as a sequence's poses.txt gives it.
struct SensorPose {
  double x = 0, y = 0, yaw = 0;
};

struct MotionDirectionConfig {
  // Association: the Mahalanobis distance (2-D) between a track's predicted centre and a
  // detection's, at most this (99% of a correct pair's distances lie within 3.03).
  double gate = 3.03;
  // What a track's predicted position may be off by beyond the centres' covariances: the speed
  // change over the gap, metres per second of uncertainty per second of gap.
  double acceleration = 3.0;
  // A detection's speed before its track has a velocity: at most this many metres per second.
  double max_speed = 20.0;
  // A track not seen for longer than this (seconds) ends.
  double max_gap = 0.5;
  // A track's displacement decides its direction once it exceeds this many of its standard
  // deviations: below, the detection keeps the listing the network gave it.
  double significance = 3.0;
  // What a box's centre may be off by beyond its covariance, as a share of its length (a standard
  // deviation per axis, added to the centre's): the box of one sweep jumps when a part of the
  // object comes into or out of view, by a fraction of its size, which the corner distributions of
  // that sweep do not know of.
  double box_jump = 0.05;
  // The displacement is measured from an anchor that moves up to the track's latest centre once it
  // is older than this (seconds) and the track has a direction, so that a track that turns keeps
  // up; an undecided track keeps its first anchor and gathers evidence for as long as it lasts.
  double anchor_age = 2.0;
  // Class indices whose boxes may be turned by a quarter turn (length and width swapped): classes
  // such as pedestrians whose long side says nothing of their heading. Other classes are only
  // ever turned by a half turn, which leaves the rectangle's listing long side first.
  std::vector<std::int32_t> quarter_turn_classes;
};

// The indices of the classes in `class_names` that `names` lists.
std::vector<std::int32_t> quarter_turn_classes_named(const std::vector<std::string>& class_names,
                                                     const std::vector<std::string>& names = {"pedestrian"});

// What every front end orients a model's detections with: the defaults, with quarter turns for its
// classes named "pedestrian".
MotionDirectionConfig motion_direction_config(const std::vector<std::string>& class_names);

class MotionDirection {
 public:
  explicit MotionDirection(const MotionDirectionConfig& config = {});

  // One sweep's detections (sensor frame), the sensor's pose and the sweep's time (seconds,
  // increasing). Each detection gets its track's id (Detection::track) and, where the track has a
  // direction, is listed to face along it (corners, scales and covariance listed anew) with
  // Detection::direction_probability the probability, under the centres' Gaussian covariances, that
  // the track moved forwards and not backwards along that heading; elsewhere the probability is
  // 0.5. Returns how many detections it turned. A time earlier than the last sweep's restarts
  // every track. Allocates only when the sweep has more detections or tracks than any before.
  std::size_t apply(std::vector<Detection>& detections, const SensorPose& sensor, double time);

  // Forgets every track (a new sequence); track ids go on counting.
  void reset();

  std::size_t tracks() const { return tracks_.size(); }

 private:
  struct Track {
    std::int64_t id = 0;
    std::int32_t cls = 0;
    double x = 0, y = 0;               // the last centre, world frame
    double xx = 0, xy = 0, yy = 0;     // its covariance
    double vx = 0, vy = 0;             // velocity over the last gap, 0 until the second sweep
    double vxx = 0, vxy = 0, vyy = 0;  // its covariance
    bool has_velocity = false;
    double anchor_x = 0, anchor_y = 0;  // where the displacement is measured from
    double anchor_xx = 0, anchor_xy = 0, anchor_yy = 0;
    double anchor_time = 0;
    double last_time = 0;
    bool has_direction = false;
    double forward_x = 0, forward_y = 0;  // the unit direction of motion, world frame
    double motion_x = 0, motion_y = 0;    // the displacement that decided it and its covariance
    double motion_xx = 0, motion_xy = 0, motion_yy = 0;
  };
  struct Pair {
    double distance;
    std::size_t track, detection;
  };
  struct WorldCentre {
    double x = 0, y = 0, xx = 0, xy = 0, yy = 0;
  };

  void update(Track& track, const WorldCentre& centre, double time) const;

  MotionDirectionConfig config_;
  std::int64_t next_id_ = 0;
  std::vector<Track> tracks_;
  // Per sweep, kept to reuse their storage.
  std::vector<WorldCentre> centres_;
  std::vector<Pair> pairs_;
  std::vector<std::int32_t> track_of_;  // per detection: its track's index, or -1
  std::vector<char> track_taken_;
  double last_time_ = 0;
  bool started_ = false;
};

// Lists `detection` (sensor frame) to face along the unit vector (forward_x, forward_y) in the
// sensor frame: of its listings turned by a half turn, and by a quarter turn where allowed, the
// one whose heading is nearest. Returns whether it was turned.
bool face_along(Detection& detection, double forward_x, double forward_y, bool quarter_turns);

// A whole sequence at once, as an offline run over a log can do it: MotionDirection's pass in
// order, then every detection that the pass left without a direction (a track's sweeps before its
// motion showed) faces as its track did when it was last decided, with that probability. `poses`
// and `times` have one entry per sweep (std::invalid_argument otherwise). Returns how many detections
// were turned in all.
std::size_t orient_sequence(std::vector<std::vector<Detection>>& sweeps, const std::vector<SensorPose>& poses,
                            const std::vector<double>& times, const MotionDirectionConfig& config = {});

// One line of a sequence's poses file: the sweep's index (its file's name, 000042.bin for 42), the
// sensor's pose and the sweep's time.
struct PosedSweep {
  std::int64_t index = 0;
  SensorPose pose;
  double time = 0;
};

// A poses file (docs/sequence-format.md): per line `INDEX X Y YAW`, or `INDEX X Y YAW TIME` with the
// sweep's time in seconds; without TIME a sweep's time is INDEX * sweep_period. Blank lines and
// lines from '#' are skipped. Lines come in increasing index and time. Throws
// model_io::FormatError naming the file, the line and what is wrong with it.
std::vector<PosedSweep> read_sensor_poses(const std::string& path, double sweep_period = 0.1);
std::vector<PosedSweep> parse_sensor_poses(const std::string& text, const std::string& source,
                                           double sweep_period = 0.1);

}  // namespace lasernet::detector
