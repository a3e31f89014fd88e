#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::detector {

// How a sweep becomes the range image ("projection" section of the model configuration,
// docs/detector-config.md). Angles are in radians here, degrees in the file.
struct ProjectionConfig {
  std::int64_t rows = 64, columns = 512;
  // Row r takes the points closest in elevation to laser_elevations[r] (descending: row 0 is the
  // top laser). Empty means uniform rows over [elevation_max, elevation_min].
  std::vector<double> laser_elevations;
  double elevation_max = 0.0, elevation_min = 0.0;
  // Column 0 starts at azimuth_left; azimuth falls to the right, as seen from the sensor.
  double azimuth_left = 0.0, azimuth_right = 0.0;
  double min_range = 0.0, max_range = 0.0;
  // Each channel c is stored as (value - offset[c]) / scale[c]: range, height, azimuth, intensity, occupancy.
  std::array<float, 5> offset{0, 0, 0, 0, 0};
  std::array<float, 5> scale{1, 1, 1, 1, 1};
  // What a floating-point intensity in a point-cloud file is divided by before normalisation: 255
  // for drivers that write 0-255 as floats. Integer PCD fields are scaled by their type's range
  // instead, and points given through the API are taken as they are.
  double intensity_scale = 1.0;
};

struct MeanShiftConfig {
  double bin_size = 0.5;   // metres, square bins in bird's-eye view
  double bandwidth = 0.5;  // K_ij = exp(-|m_i - m_j|^2 / (2 bandwidth^2)): dx = dy = bandwidth
  int iterations = 3;
  double merge_distance = 0.25;  // bins whose means end closer than this are one cluster
};

struct NmsConfig {
  double iou_threshold = 0.1;  // the least overlap that suppresses
  bool adaptive = true;        // raise it by what two adjacent boxes reach when off by sigma_1 + sigma_2
};

// How the scales of a cluster's pixels make the fused box's scale. The pixels of one object see the
// same points, so their errors move together: under kCorrelated every member's error is its own
// scale times one shared standard Laplace variable, which makes the fused corner's error the
// weighted mean of the members' scales times that variable. kIndependent is LaserNet's rule,
// sigma^2 = (sum_j 1 / sigma_j^2)^-1, which holds only for independent errors.
enum class ScaleFusion { kCorrelated, kIndependent };

// A monotone map of a predicted Laplace scale b (metres): sqrt((k b)^2 + c^2). k widens or narrows
// every scale; c is a floor for errors the network's scale does not see (annotation noise of the
// labels it learnt from, a corner that fusion placed beside the points). Identity: k = 1, c = 0.
struct ScaleMap {
  double k = 1.0, c = 0.0;
  double apply(double b) const { return std::sqrt(k * k * b * b + c * c); }
};

// One class's calibration of its detections: `range_offset` metres moves every box away from the
// sensor along the ray to its centre (a network that places boxes short of the truth, towards the
// surface its points lie on, is corrected by a positive offset); then the maps of the corner scales
// along the box's heading and across it.
struct ClassCalibration {
  double range_offset = 0.0;
  ScaleMap along, across;
};

struct PostprocessConfig {
  double score_threshold = 0.1;  // a pixel proposes its best class only if that class is this likely
  double min_detection_score = 0.0;
  std::int64_t max_detections = 200;
  MeanShiftConfig mean_shift;
  // One per head class, in the head's order: `mean_shift` with that class's overrides from the
  // section's "classes" object (a car's centres spread over metres, a pedestrian's over decimetres).
  std::vector<MeanShiftConfig> class_mean_shift;
  NmsConfig nms;
  ScaleFusion scale_fusion = ScaleFusion::kCorrelated;
  // One per head class, in the head's order, from the section's "calibration" object
  // (lasernet-calibrate fits it); no offset and identity maps for a class it does not name.
  std::vector<ClassCalibration> class_calibration;
  bool has_calibration = false;  // the section names at least one class
};

struct DetectorConfig {
  ProjectionConfig projection;
  PostprocessConfig postprocess;
  std::vector<std::string> classes;
  std::vector<std::int64_t> components;
};

// Reads the detector's sections of a model configuration; absent sections and fields take the
// documented defaults (uniform HDL-64E field of view +2 to -24.9 deg, front 90 deg, 64 x 512).
// Errors name the field. Throws model_io::FormatError.
DetectorConfig parse_detector_config(const std::string& json_text, const std::string& source);

}  // namespace lasernet::detector
