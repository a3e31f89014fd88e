#pragma once

#include <array>
#include <string>
#include <vector>

#include "lasernet/detector/box.h"

namespace lasernet::evaluation {

struct Series {
  std::string name;
  std::vector<double> x, y;
  bool dashed = false;
};

// Line plot over [x0, x1] x [y0, y1] with axes, ticks, labels and a legend, as an SVG file.
void write_line_plot(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::string& y_label, const std::vector<Series>& series, double x0, double x1, double y0,
                     double y1);

// Histogram of `values` in `bins` equal bins over [lo, hi].
void write_histogram(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::vector<double>& values, int bins, double lo, double hi);

struct BevBox {
  detector::Corners corners{};
  std::array<float, 8> scales{};  // drawn as a circle of radius sigma at each corner (0: none)
  bool truth = false;
  std::string label;
};

// Bird's-eye view of a sweep (x forward up the page): points, ground truth and detections with
// their corner uncertainty, over x in [0, extent] ahead and y in [-extent / 2, extent / 2].
void write_bev(const std::string& path, const std::string& title, const std::vector<std::array<float, 2>>& points,
               const std::vector<BevBox>& boxes, double extent);

}  // namespace lasernet::evaluation
