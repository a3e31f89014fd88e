// lasernet-label-uncertainty: the paper's label-scale heuristic over a lasernet-sim sequence (or
// any sequence in its layout): per label, the IoU between the label and the convex hull of its
// track's points aggregated into it, mapped to a Laplace scale b = alpha exp(-beta iou) + gamma.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/evaluation/svg_plot.h"
#include "lasernet/label_uncertainty/label_uncertainty.h"
#include "sequence_json.h"

namespace {

namespace lu = lasernet::label_uncertainty;

constexpr const char* kUsage =
    "usage: lasernet-label-uncertainty --sequence DIR [--out FILE.json] [--histogram FILE.svg]\n"
    "                                  [--anchors CLASS=B0,BHALF,B1]... [--ground-clearance M] [--sensor-height M]\n"
    "  DIR holds sweeps/NNNNNN.bin and labels/NNNNNN.json as lasernet-sim writes them.\n"
    "  --anchors  the scale at IoU 0, 0.5 and 1 (the paper's b(0) -> b(0.5) -> b(1)); defaults are the\n"
    "             paper's best row: vehicle=2.00,0.05,0.01 bike=1.00,0.05,0.01 pedestrian=0.50,0.05,0.01\n"
    "  Points count for a label when inside its rectangle and higher than GROUND-CLEARANCE (0.2 m) above\n"
    "  the ground at -SENSOR-HEIGHT (1.73 m), so ground returns do not fill the hull.\n"
    "  Writes per label: sweep, track, class, points, iou, label_scale (default DIR/label_uncertainty.json).\n";

}  // namespace

int main(int argc, char** argv) {
  std::string sequence, out, histogram;
  double clearance = 0.2, sensor_height = 1.73;
  std::map<std::string, lu::ScaleMapping> mappings;
  std::map<std::string, std::array<double, 3>> anchors = {
      {"vehicle", {2.0, 0.05, 0.01}}, {"bike", {1.0, 0.05, 0.01}}, {"pedestrian", {0.5, 0.05, 0.01}}};
  try {
    for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
      if (arg.help()) {
        std::fputs(kUsage, stdout);
        return 0;
      }
      const std::string& v = arg.value();
      if (arg.is("--sequence")) sequence = v;
      else if (arg.is("--out")) out = v;
      else if (arg.is("--histogram")) histogram = v;
      else if (arg.is("--ground-clearance")) clearance = arg.as_double();
      else if (arg.is("--sensor-height")) sensor_height = arg.as_double();
      else if (arg.is("--anchors")) {
        const auto eq = v.find('=');
        double b[3];
        if (eq == std::string::npos || std::sscanf(v.c_str() + eq + 1, "%lf,%lf,%lf", &b[0], &b[1], &b[2]) != 3)
          throw std::invalid_argument("--anchors is CLASS=B0,BHALF,B1, got '" + v + "'");
        anchors[v.substr(0, eq)] = {b[0], b[1], b[2]};
      } else arg.reject();
    }
    if (sequence.empty()) throw std::invalid_argument("--sequence is required");
    for (const auto& [cls, a] : anchors) mappings[cls] = lu::scale_mapping_from_anchors(a[0], a[1], a[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-label-uncertainty: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    if (out.empty()) out = sequence + "/label_uncertainty.json";
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(sequence + "/labels"))
      if (entry.path().extension() == ".json") names.push_back(entry.path().stem().string());
    std::sort(names.begin(), names.end());
    if (names.empty()) throw std::runtime_error(sequence + "/labels: no label files");
    struct Entry {
      int sweep;
      std::int64_t track;
      std::string cls;
      std::size_t observation;
    };
    std::map<std::int64_t, std::vector<lu::TrackObservation>> tracks;
    std::vector<Entry> entries;
    for (const std::string& name : names) {
      const nlohmann::json labels = lasernet::tools::read_json_file(sequence + "/labels/" + name + ".json");
      const auto points = lasernet::detector::read_kitti_bin(sequence + "/sweeps/" + name + ".bin");
      for (const auto& object : labels.at("objects")) {
        lu::TrackObservation o;
        o.label = lasernet::tools::box_from_json(object.at("label_sensor"));
        for (const auto& p : points)
          if (p.z > -sensor_height + clearance && lu::inside(o.label, {p.x, p.y})) o.points.push_back({p.x, p.y});
        const std::int64_t track = object.at("track").get<std::int64_t>();
        entries.push_back({labels.at("sweep").get<int>(), track, object.at("class").get<std::string>(), tracks[track].size()});
        tracks[track].push_back(std::move(o));
      }
    }
    nlohmann::json result = nlohmann::json::array();
    std::map<std::string, std::vector<double>> ious;
    for (const Entry& e : entries) {
      const auto& track = tracks[e.track];
      const double iou = lu::hull_iou(track, e.observation);
      const auto mapping = mappings.find(e.cls);
      if (mapping == mappings.end()) throw std::runtime_error("class '" + e.cls + "' has no --anchors");
      result.push_back({{"sweep", e.sweep}, {"track", e.track}, {"class", e.cls},
                        {"points", track[e.observation].points.size()}, {"iou", iou}, {"label_scale", mapping->second(iou)}});
      ious[e.cls].push_back(iou);
    }
    lasernet::tools::write_text_file(out, result.dump(1) + "\n");
    std::printf("%zu labels of %zu tracks in %zu sweeps -> %s\n", entries.size(), tracks.size(), names.size(), out.c_str());
    std::printf("IoU histogram (10 bins over [0, 1]):\n");
    std::vector<double> all;
    for (const auto& [cls, values] : ious) {
      int bins[10] = {0};
      for (double v : values) ++bins[std::min(9, static_cast<int>(v * 10))];
      std::printf("  %-11s", cls.c_str());
      for (int b : bins) std::printf(" %5d", b);
      std::printf("\n");
      all.insert(all.end(), values.begin(), values.end());
    }
    if (!histogram.empty())
      lasernet::evaluation::write_histogram(histogram, "IoU of label and aggregated-point hull", "IoU", all, 20, 0.0, 1.0);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-label-uncertainty: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-label-uncertainty");
}
