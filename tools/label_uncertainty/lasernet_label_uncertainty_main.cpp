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

struct Options {
  std::string sequence, out, histogram;
  double clearance = 0.2, sensor_height = 1.73;
  std::map<std::string, lu::ScaleMapping> mappings;
};

// False when --help was asked for (and printed). Throws std::invalid_argument naming the problem.
bool parse_options(int argc, char** argv, Options& o) {
  std::map<std::string, std::array<double, 3>> anchors = {
      {"vehicle", {2.0, 0.05, 0.01}}, {"bike", {1.0, 0.05, 0.01}}, {"pedestrian", {0.5, 0.05, 0.01}}};
  for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--sequence")) {
      o.sequence = arg.value();
    } else if (arg.is("--out")) {
      o.out = arg.value();
    } else if (arg.is("--histogram")) {
      o.histogram = arg.value();
    } else if (arg.is("--ground-clearance")) {
      o.clearance = arg.as_double();
    } else if (arg.is("--sensor-height")) {
      o.sensor_height = arg.as_double();
    } else if (arg.is("--anchors")) {
      const std::string& v = arg.value();
      const auto eq = v.find('=');
      double b[3];
      if (eq == std::string::npos || std::sscanf(v.c_str() + eq + 1, "%lf,%lf,%lf", &b[0], &b[1], &b[2]) != 3)
        throw std::invalid_argument("--anchors is CLASS=B0,BHALF,B1, got '" + v + "'");
      anchors[v.substr(0, eq)] = {b[0], b[1], b[2]};
    } else {
      arg.reject();
    }
  }
  if (o.sequence.empty()) throw std::invalid_argument("--sequence is required");
  if (o.out.empty()) o.out = o.sequence + "/label_uncertainty.json";
  for (const auto& [cls, a] : anchors) o.mappings[cls] = lu::scale_mapping_from_anchors(a[0], a[1], a[2]);
  return true;
}

struct Entry {
  int sweep;
  std::int64_t track;
  std::string cls;
  std::size_t observation;
};

// Every label of the sequence with the points inside its box, grouped by track.
struct Labels {
  std::vector<std::string> names;
  std::map<std::int64_t, std::vector<lu::TrackObservation>> tracks;
  std::vector<Entry> entries;
};

Labels gather_labels(const Options& o) {
  Labels l;
  for (const auto& entry : std::filesystem::directory_iterator(o.sequence + "/labels"))
    if (entry.path().extension() == ".json") l.names.push_back(entry.path().stem().string());
  std::sort(l.names.begin(), l.names.end());
  if (l.names.empty()) throw std::runtime_error(o.sequence + "/labels: no label files");
  for (const std::string& name : l.names) {
    const nlohmann::json labels = lasernet::tools::read_json_file(o.sequence + "/labels/" + name + ".json");
    const auto points = lasernet::detector::read_kitti_bin(o.sequence + "/sweeps/" + name + ".bin");
    for (const auto& object : labels.at("objects")) {
      lu::TrackObservation observation;
      observation.label = lasernet::tools::box_from_json(object.at("label_sensor"));
      for (const auto& p : points)
        if (p.z > -o.sensor_height + o.clearance && lu::inside(observation.label, {p.x, p.y}))
          observation.points.push_back({p.x, p.y});
      const std::int64_t track = object.at("track").get<std::int64_t>();
      l.entries.push_back(
          {labels.at("sweep").get<int>(), track, object.at("class").get<std::string>(), l.tracks[track].size()});
      l.tracks[track].push_back(std::move(observation));
    }
  }
  return l;
}

void print_histograms(const Options& o, const std::map<std::string, std::vector<double>>& ious) {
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
  if (!o.histogram.empty())
    lasernet::evaluation::write_histogram(o.histogram, "IoU of label and aggregated-point hull", "IoU", all, 20, 0.0,
                                          1.0);
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-label-uncertainty: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    const Labels labels = gather_labels(options);
    nlohmann::json result = nlohmann::json::array();
    std::map<std::string, std::vector<double>> ious;
    for (const Entry& e : labels.entries) {
      const auto& track = labels.tracks.at(e.track);
      const double iou = lu::hull_iou(track, e.observation);
      const auto mapping = options.mappings.find(e.cls);
      if (mapping == options.mappings.end()) throw std::runtime_error("class '" + e.cls + "' has no --anchors");
      result.push_back({{"sweep", e.sweep},
                        {"track", e.track},
                        {"class", e.cls},
                        {"points", track[e.observation].points.size()},
                        {"iou", iou},
                        {"label_scale", mapping->second(iou)}});
      ious[e.cls].push_back(iou);
    }
    lasernet::tools::write_text_file(options.out, result.dump(1) + "\n");
    std::printf("%zu labels of %zu tracks in %zu sweeps -> %s\n", labels.entries.size(), labels.tracks.size(),
                labels.names.size(), options.out.c_str());
    print_histograms(options, ious);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-label-uncertainty: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-label-uncertainty");
}
