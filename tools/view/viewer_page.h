#pragma once

// The viewer's page: a sweep (or a sequence of them) with its detections, truth and labels, as one
// self-contained HTML file (three.js and the viewer's script inside; docs/viewer-format.md).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/range_image.h"

namespace lasernet::tools {

// One box as the page draws it: a detection (with its corners and their Laplace scales along and
// across the heading) or an outline of a true box or a label (no corners).
struct ViewerBox {
  std::string cls;
  double score = 0.0;
  double center_x = 0.0, center_y = 0.0, heading = 0.0, length = 0.0, width = 0.0;
  bool has_corners = false;
  std::array<double, 8> corners{}, corner_scales{};
};

struct ViewerSweep {
  std::string name;
  std::vector<detector::Point> points;
  // The range image as the page's strip: rows x columns bytes, 0 for an empty cell, 1 (near) to
  // 255 (at the projection's max_range).
  std::int64_t rows = 0, columns = 0;
  std::vector<std::uint8_t> range;
  std::vector<ViewerBox> detections, truth, labels;
  bool has_truth = false, has_labels = false;
  int calibrated = -1;  // 1 or 0 as the detections say; -1 unknown
};

struct ViewerPageOptions {
  std::string title = "lasernet-view";
  double sensor_height = 1.73;     // the ground, metres below the sensor: where boxes stand
  std::string start_mode = "top";  // "top" (top-down) or "orbit"
};

// The projection a page's strip uses without a model: HDL-64E's field of view (2 to -24.9 deg),
// all the way round, 64 x 1024 cells, 120 m.
detector::ProjectionConfig default_strip_projection();

// Fills `sweep.range` (and rows, columns) from its points through `projection`.
void project_strip(ViewerSweep& sweep, const detector::ProjectionConfig& projection);

// The detections lasernet-detect's JSON holds; throws std::runtime_error naming `source` and the
// field on a malformed file.
std::vector<ViewerBox> boxes_from_detection_json(const std::string& json_text, const std::string& source,
                                                 int& calibrated);

// The detections of the detector's last sweep.
std::vector<ViewerBox> boxes_from_detector(const detector::Detector& detector);

// A simulator label file (labels/NAME.json): its true boxes and its annotated labels, sensor frame.
void read_sequence_labels(const std::string& path, ViewerSweep& sweep);

// The page; throws std::invalid_argument when `sweeps` is empty.
std::string viewer_page_html(const std::vector<ViewerSweep>& sweeps, const ViewerPageOptions& options);

}  // namespace lasernet::tools
