// lasernet-sim: synthetic LiDAR sequences with tracks, ego motion, true and annotated labels.
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "argument_reader.h"
#include "checked_output.h"
#include "lidar.h"
#include "scene.h"
#include "sequence_json.h"

namespace {

// As std::ostream writes a double by default (6 significant digits), which poses.txt has always had.
std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

constexpr const char* kUsage =
    "usage: lasernet-sim --out DIR [--sweeps N] [--seed S] [--azimuth-steps A] [--elevation-table FILE.json]\n"
    "                    [--vehicles N] [--bikes N] [--pedestrians N] [--annotation-noise BASE,SCALE]\n"
    "Writes DIR/sweeps/NNNNNN.bin (KITTI float32 x y z intensity, sensor frame), DIR/labels/NNNNNN.json\n"
    "(per object: track, class, points, the annotated label and the true box in the sensor and the\n"
    "global frame) and DIR/poses.txt (sweep x y yaw of the sensor, global frame), at 10 Hz.\n"
    "Annotation noise: Laplace with scale BASE + SCALE / sqrt(points) on the centre (per axis), a\n"
    "quarter of that on length and width, and (BASE + SCALE / sqrt(points)) / 2 rad on heading\n"
    "(defaults 0.03,0.6): objects seen by few points are labelled worse, as the paper assumes.\n";

nlohmann::json box_json(double x, double y, double yaw, double length, double width) {
  return {
      {"center", {x, y}}, {"heading", std::atan2(std::sin(yaw), std::cos(yaw))}, {"length", length}, {"width", width}};
}

double laplace(std::mt19937_64& rng, double scale) {
  std::exponential_distribution<double> e(1.0);
  return (std::uniform_real_distribution<double>(0, 1)(rng) < 0.5 ? -1 : 1) * scale * e(rng);
}

struct Options {
  std::string out;
  int sweeps = 20;
  std::uint64_t seed = 1;
  double noise_base = 0.03, noise_scale = 0.6;
  lasernet::sim::SceneConfig scene;
  lasernet::sim::LidarConfig lidar;
};

// False when --help was asked for (and printed). Throws std::invalid_argument naming the problem.
bool parse_options(int argc, char** argv, Options& o) {
  std::string table;
  for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--out")) {
      o.out = arg.value();
    } else if (arg.is("--sweeps")) {
      o.sweeps = arg.as_int();
    } else if (arg.is("--seed")) {
      o.seed = arg.as_u64();
    } else if (arg.is("--azimuth-steps")) {
      o.lidar.azimuth_steps = arg.as_int();
    } else if (arg.is("--elevation-table")) {
      table = arg.value();
    } else if (arg.is("--vehicles")) {
      o.scene.vehicles = arg.as_int();
    } else if (arg.is("--bikes")) {
      o.scene.bikes = arg.as_int();
    } else if (arg.is("--pedestrians")) {
      o.scene.pedestrians = arg.as_int();
    } else if (arg.is("--annotation-noise")) {
      const std::string& v = arg.value();
      if (v.find(',') == std::string::npos || std::sscanf(v.c_str(), "%lf,%lf", &o.noise_base, &o.noise_scale) != 2)
        throw std::invalid_argument("--annotation-noise is BASE,SCALE, got '" + v + "'");
    } else {
      arg.reject();
    }
  }
  if (o.out.empty()) throw std::invalid_argument("--out is required");
  if (o.sweeps < 1 || o.lidar.azimuth_steps < 16)
    throw std::invalid_argument("--sweeps >= 1 and --azimuth-steps >= 16");
  if (!table.empty()) {
    // Named, not a temporary: the range-for would otherwise iterate a destroyed document.
    const nlohmann::json calibration = lasernet::tools::read_json_file(table);
    for (const auto& laser : calibration.at("lasers"))
      o.lidar.elevations.push_back(laser.at("vert_correction").get<double>());
  }
  return true;
}

// The labels of one sweep: every actor the LiDAR hit, its true box and an annotation whose noise
// grows as its point count falls. Draws from `rng` in a fixed order, so a seed gives one sequence.
nlohmann::json label_sweep(const Options& o, int sweep, const lasernet::sim::Scene& scene,
                           const std::vector<std::int32_t>& hit, std::mt19937_64& rng) {
  const lasernet::sim::Pose& ego = scene.ego();
  std::vector<int> seen(scene.actors().size(), 0);
  for (std::int32_t a : hit)
    if (a >= 0) ++seen[static_cast<std::size_t>(a)];
  nlohmann::json labels = {
      {"sweep", sweep}, {"time", 0.1 * sweep}, {"pose", {{"x", ego.x}, {"y", ego.y}, {"yaw", ego.yaw}}}};
  labels["objects"] = nlohmann::json::array();
  const double c = std::cos(ego.yaw), sn = std::sin(ego.yaw);
  auto to_sensor = [&](double x, double y, double yaw, double l, double w) {
    const double dx = x - ego.x, dy = y - ego.y;
    return box_json(c * dx + sn * dy, -sn * dx + c * dy, yaw - ego.yaw, l, w);
  };
  for (std::size_t a = 0; a < scene.actors().size(); ++a) {
    if (seen[a] == 0) continue;
    const auto& actor = scene.actors()[a];
    const auto& b = actor.body;
    const double sigma = o.noise_base + o.noise_scale / std::sqrt(static_cast<double>(seen[a]));
    const double ax = b.x + laplace(rng, sigma), ay = b.y + laplace(rng, sigma);
    const double ayaw = b.yaw + laplace(rng, sigma / 2);
    const double al = std::max(0.2, b.length + laplace(rng, sigma / 4));
    const double aw = std::max(0.2, b.width + laplace(rng, sigma / 4));
    labels["objects"].push_back({{"track", actor.track},
                                 {"class", actor.cls},
                                 {"points", seen[a]},
                                 {"annotation_noise", sigma},
                                 {"label_sensor", to_sensor(ax, ay, ayaw, al, aw)},
                                 {"label_global", box_json(ax, ay, ayaw, al, aw)},
                                 {"true_sensor", to_sensor(b.x, b.y, b.yaw, b.length, b.width)},
                                 {"true_global", box_json(b.x, b.y, b.yaw, b.length, b.width)}});
  }
  return labels;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    if (!parse_options(argc, argv, o)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-sim: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    std::filesystem::create_directories(o.out + "/sweeps");
    std::filesystem::create_directories(o.out + "/labels");
    lasernet::sim::Scene scene(o.scene, o.seed);
    std::mt19937_64 lidar_rng(o.seed * 7919 + 1), annotation_rng(o.seed * 104729 + 2);
    std::string poses;
    std::vector<lasernet::detector::Point> points;
    std::vector<std::int32_t> hit;
    std::size_t labels_written = 0;
    for (int s = 0; s < o.sweeps; ++s) {
      lasernet::sim::scan(o.lidar, scene, lidar_rng, points, hit);
      char name[32];
      std::snprintf(name, sizeof(name), "%06d", s);
      lasernet::tools::write_text_file(o.out + "/sweeps/" + name + ".bin",
                                       std::string(reinterpret_cast<const char*>(points.data()), points.size() * 16));
      const lasernet::sim::Pose& ego = scene.ego();
      poses += std::to_string(s) + " " + number(ego.x) + " " + number(ego.y) + " " + number(ego.yaw) + "\n";
      const nlohmann::json labels = label_sweep(o, s, scene, hit, annotation_rng);
      labels_written += labels["objects"].size();
      lasernet::tools::write_text_file(o.out + "/labels/" + name + ".json", labels.dump(1) + "\n");
      scene.step(0.1);
    }
    lasernet::tools::write_text_file(o.out + "/poses.txt", poses);
    std::printf("wrote %d sweeps and %zu labels of %zu tracks to %s\n", o.sweeps, labels_written, scene.actors().size(),
                o.out.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-sim: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-sim");
}
