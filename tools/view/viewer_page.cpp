#include "viewer_page.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "lasernet/model_io/file_bytes.h"
#include "viewer_assets.h"

namespace lasernet::tools {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Positions are stored as int16 centimetres: +-327 m, beyond any LiDAR's range.
constexpr double kMaxCoordinate = 327.0;

// The classes' colours; a class not named here takes the next of the fallback ones.
const char* colour_of(const std::string& cls, std::size_t& next_fallback) {
  if (cls == "vehicle") return "#ff4a3d";
  if (cls == "bike") return "#ffc21a";
  if (cls == "pedestrian") return "#2ee06b";
  static const char* fallback[] = {"#4aa3ff", "#c26bff", "#ff8c1a", "#1ae0e0"};
  return fallback[next_fallback++ % 4];
}

std::string base64(const void* data, std::size_t size) {
  static const char alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* b = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  for (std::size_t i = 0; i < size; i += 3) {
    const unsigned v = (b[i] << 16) | ((i + 1 < size ? b[i + 1] : 0) << 8) | (i + 2 < size ? b[i + 2] : 0);
    out += alphabet[(v >> 18) & 63];
    out += alphabet[(v >> 12) & 63];
    out += i + 1 < size ? alphabet[(v >> 6) & 63] : '=';
    out += i + 2 < size ? alphabet[v & 63] : '=';
  }
  return out;
}

nlohmann::json box_json(const ViewerBox& b) {
  nlohmann::json j = {{"class", b.cls},       {"score", b.score},   {"center", {b.center_x, b.center_y}},
                      {"heading", b.heading}, {"length", b.length}, {"width", b.width}};
  if (b.has_corners) {
    j["corners"] = nlohmann::json::array();
    j["corner_scales"] = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) {
      j["corners"].push_back({b.corners[2 * c], b.corners[2 * c + 1]});
      j["corner_scales"].push_back({b.corner_scales[2 * c], b.corner_scales[2 * c + 1]});
    }
  }
  return j;
}

ViewerBox box_of_label(const nlohmann::json& object, const char* key, const std::string& source) {
  const nlohmann::json& box = object.at(key);
  ViewerBox b;
  b.cls = object.at("class").get<std::string>();
  b.center_x = box.at("center").at(0).get<double>();
  b.center_y = box.at("center").at(1).get<double>();
  b.heading = box.at("heading").get<double>();
  b.length = box.at("length").get<double>();
  b.width = box.at("width").get<double>();
  if (!std::isfinite(b.center_x + b.center_y + b.heading + b.length + b.width))
    throw std::runtime_error(source + ": a '" + std::string(key) + "' box has a non-finite value");
  return b;
}

// The JSON text to embed in a <script>: "</" would end the script element early.
std::string script_safe(std::string text) {
  for (std::size_t at = 0; (at = text.find("</", at)) != std::string::npos; at += 3) text.replace(at, 2, "<\\/");
  return text;
}

}  // namespace

detector::ProjectionConfig default_strip_projection() {
  detector::ProjectionConfig p;
  p.rows = 64;
  p.columns = 1024;
  p.elevation_max = 2.0 * kPi / 180.0;
  p.elevation_min = -24.9 * kPi / 180.0;
  p.azimuth_left = kPi;
  p.azimuth_right = -kPi;
  p.min_range = 0.5;
  p.max_range = 120.0;
  return p;
}

void project_strip(ViewerSweep& sweep, const detector::ProjectionConfig& projection) {
  detector::RangeImage image(projection);
  image.project(sweep.points.data(), sweep.points.size());
  sweep.rows = projection.rows;
  sweep.columns = projection.columns;
  const std::size_t cells = static_cast<std::size_t>(projection.rows * projection.columns);
  sweep.range.assign(cells, 0);
  const double max_range = projection.max_range > 0.0 ? projection.max_range : 120.0;
  const std::int32_t* holder = image.cell_points();
  for (std::size_t cell = 0; cell < cells; ++cell) {
    if (holder[cell] < 0) continue;
    const detector::Point& p = sweep.points[static_cast<std::size_t>(holder[cell])];
    const double range = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    sweep.range[cell] = static_cast<std::uint8_t>(1 + std::lround(254.0 * std::min(range / max_range, 1.0)));
  }
}

std::vector<ViewerBox> boxes_from_detection_json(const std::string& json_text, const std::string& source,
                                                 int& calibrated) {
  std::vector<ViewerBox> boxes;
  try {
    const nlohmann::json j = nlohmann::json::parse(json_text);
    calibrated = j.contains("calibrated") ? (j.at("calibrated").get<bool>() ? 1 : 0) : -1;
    for (const nlohmann::json& d : j.at("detections")) {
      ViewerBox b;
      b.cls = d.at("class").get<std::string>();
      b.score = d.at("score").get<double>();
      b.center_x = d.at("center").at(0).get<double>();
      b.center_y = d.at("center").at(1).get<double>();
      b.heading = d.at("heading").get<double>();
      b.length = d.at("length").get<double>();
      b.width = d.at("width").get<double>();
      if (d.contains("corners") && d.contains("corner_scales")) {
        b.has_corners = true;
        for (int c = 0; c < 4; ++c)
          for (int k = 0; k < 2; ++k) {
            b.corners[static_cast<std::size_t>(2 * c + k)] = d.at("corners").at(c).at(k).get<double>();
            b.corner_scales[static_cast<std::size_t>(2 * c + k)] = d.at("corner_scales").at(c).at(k).get<double>();
          }
      }
      boxes.push_back(b);
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(source + ": not lasernet-detect's JSON: " + e.what());
  }
  return boxes;
}

std::vector<ViewerBox> boxes_from_detector(const detector::Detector& detector) {
  std::vector<ViewerBox> boxes;
  for (const detector::Detection& d : detector.detections()) {
    ViewerBox b;
    b.cls = detector.class_name(d.cls);
    b.score = d.score;
    b.center_x = d.box.center_x;
    b.center_y = d.box.center_y;
    b.heading = d.box.heading;
    b.length = d.box.length;
    b.width = d.box.width;
    b.has_corners = true;
    for (std::size_t k = 0; k < 8; ++k) {
      b.corners[k] = d.corners[k];
      b.corner_scales[k] = d.corner_scales[k];
    }
    boxes.push_back(b);
  }
  return boxes;
}

void read_sequence_labels(const std::string& path, ViewerSweep& sweep) {
  const std::string text = model_io::read_text_file(path);
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    for (const nlohmann::json& object : j.at("objects")) {
      sweep.truth.push_back(box_of_label(object, "true_sensor", path));
      sweep.labels.push_back(box_of_label(object, "label_sensor", path));
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": not a simulator label file (docs/sequence-format.md): " + e.what());
  }
  sweep.has_truth = sweep.has_labels = true;
}

std::string viewer_page_html(const std::vector<ViewerSweep>& sweeps, const ViewerPageOptions& options) {
  if (sweeps.empty()) throw std::invalid_argument("viewer page: no sweeps");
  nlohmann::json data;
  data["version"] = 1;
  data["sensor_height"] = options.sensor_height;
  data["start_mode"] = options.start_mode;
  data["classes"] = nlohmann::json::object();
  std::size_t next_fallback = 0;
  const auto name_class = [&](const std::string& cls) {
    if (!data["classes"].contains(cls)) data["classes"][cls] = colour_of(cls, next_fallback);
  };
  for (const char* cls : {"vehicle", "bike", "pedestrian"}) name_class(cls);
  data["sweeps"] = nlohmann::json::array();
  for (const ViewerSweep& s : sweeps) {
    std::vector<std::int16_t> xyz;
    std::vector<std::uint8_t> intensity;
    xyz.reserve(3 * s.points.size());
    intensity.reserve(s.points.size());
    for (const detector::Point& p : s.points) {
      const double c[3] = {p.x, p.y, p.z};
      if (!(std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]))) continue;
      if (std::fabs(c[0]) > kMaxCoordinate || std::fabs(c[1]) > kMaxCoordinate || std::fabs(c[2]) > kMaxCoordinate)
        continue;
      for (double v : c) xyz.push_back(static_cast<std::int16_t>(std::lround(v * 100.0)));
      const double i = std::isfinite(p.intensity) ? std::clamp(double(p.intensity), 0.0, 1.0) : 0.0;
      intensity.push_back(static_cast<std::uint8_t>(std::lround(i * 255.0)));
    }
    nlohmann::json sweep;
    sweep["name"] = s.name;
    sweep["points"] = {{"count", intensity.size()},
                       {"xyz_cm", base64(xyz.data(), xyz.size() * sizeof(std::int16_t))},
                       {"intensity_u8", base64(intensity.data(), intensity.size())}};
    sweep["range_image"] = {
        {"rows", s.rows}, {"columns", s.columns}, {"range_u8", base64(s.range.data(), s.range.size())}};
    sweep["detections"] = nlohmann::json::array();
    for (const ViewerBox& b : s.detections) {
      name_class(b.cls);
      sweep["detections"].push_back(box_json(b));
    }
    if (s.calibrated >= 0) sweep["calibrated"] = s.calibrated == 1;
    if (s.has_truth) {
      sweep["truth"] = nlohmann::json::array();
      for (const ViewerBox& b : s.truth) sweep["truth"].push_back(box_json(b));
    }
    if (s.has_labels) {
      sweep["labels"] = nlohmann::json::array();
      for (const ViewerBox& b : s.labels) sweep["labels"].push_back(box_json(b));
    }
    data["sweeps"].push_back(sweep);
  }
  std::string legend;
  for (const auto& [cls, colour] : data["classes"].items())
    legend +=
        "<span><span class='swatch' style='background:" + colour.get<std::string>() + "'></span>" + cls + "</span>";
  std::string escaped_title;
  for (const char c : options.title) escaped_title += c == '<' ? "&lt;" : c == '&' ? "&amp;" : std::string(1, c);
  std::string html;
  html += "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>" + escaped_title + "</title>\n<style>";
  html += lasernet_viewer_style;
  html += "</style></head><body><div id='layout'><div id='view'></div><canvas id='strip'></canvas>";
  html += "<div id='panel'><h1 id='sweep-name'></h1><div id='summary'></div><div id='legend'>" + legend +
          "<span>truth: white dashes</span><span>labels: grey dashes</span></div>"
          "<div class='help'>drag: turn (top-down: pan); shift-drag: pan; wheel: zoom; t: top-down / orbit; "
          "n or right, p or left: next, previous sweep; c: colour by height / intensity; click a box or a row "
          "to select it. Corner rhombi: 50% (solid) and 90% (dashed) regions of its Laplace distribution. "
          "Strip: the range image, near bright, far dark.</div>"
          "<div>view: <span id='mode'></span></div><pre id='details'></pre><ul id='detections'></ul></div></div>\n";
  html += "<script>window.LASERNET_VIEW = " + script_safe(data.dump()) + ";</script>\n";
  // three.js's CommonJS build, given a module object to fill; THREE is what it exports.
  html += "<script>(function () { var module = {exports: {}}; var exports = module.exports;\n";
  html += lasernet_viewer_three_js;
  html += "\nwindow.THREE = module.exports; })();</script>\n<script>";
  html += lasernet_viewer_script;
  html += "</script></body></html>\n";
  return html;
}

}  // namespace lasernet::tools
