// lasernet-detect: one sweep (or a folder of them) in, objects with Laplace-distributed corners out
// (JSON or KITTI labels).
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <new>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "folder_run.h"
#if defined(LASERNET_WITH_BAGS)
#include "bag_input.h"
#endif
#include "kitti_labels.h"
#include "lasernet/detector/detector.h"
#include "lasernet/detector/motion_direction.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/detector/point_fields.h"
#include "lasernet/model_io/atomic_file.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-detect --model M.lnw --input SWEEP.bin|SWEEP.pcd [--output FILE] [--format json|kitti]\n"
    "                       [--threads N] [--precision fp32|bf16|int8] [--profile] [--sensor-height H]\n"
    "                       [--calib CALIB.txt [--image-size WxH] [--keep-outside-image]]\n"
    "                       [--intensity-scale S] [--uncalibrated] [--proposals FILE]\n"
    "       lasernet-detect --model M.lnw --input SWEEP_DIR --output OUT_DIR [--calib CALIB.txt|CALIB_DIR]\n"
    "                       [--poses POSES.txt [--sweep-period S]]\n"
    "       lasernet-detect --model M.lnw --input DRIVE.bag --topic /points --output OUT_DIR [--format F]\n"
    "                       [--resume] [--shard I/N] [--jobs K] ...\n"
    "  --input  one sweep (KITTI .bin or PCD), its detections to standard output or --output FILE; or\n"
    "         a folder, every .bin and .pcd in it run through one loaded detector, the detections of\n"
    "         NAME.bin in OUT_DIR/NAME.json (kitti: NAME.txt, KITTI's label_2 layout). A sweep that\n"
    "         cannot be read or run is named on stderr and skipped; the exit status is then 1. Every\n"
    "         output file appears whole or not at all (written aside, then renamed into place)\n"
    "  folder runs: a progress line on stderr when it is a terminal, a summary line at the end;\n"
    "         SIGINT or SIGTERM finish the sweeps in hand, print the summary and exit 130 or 143\n"
    "  bags   every sensor_msgs/PointCloud2 of --topic in a ROS bag, in order, the detections of each in\n"
    "         OUT_DIR/SECONDS.NANOSECONDS.json (kitti: .txt), named by the message's stamp; a cloud that\n"
    "         cannot be read is named on stderr with the reason and skipped (exit status 1). Only in a\n"
    "         build with ROS (-DLASERNET_ROS)\n"
    "  --poses  a folder that is one sequence (a drive) and the sensor's pose for each sweep (lines\n"
    "         INDEX X Y YAW [TIME] in a fixed frame, metres and radians; INDEX is the sweep's file name,\n"
    "         000042.bin for 42; TIME in seconds, else INDEX * --sweep-period, default 0.1): every box\n"
    "         faces the way its object moves. Detections are followed from sweep to sweep; once a\n"
    "         track's motion is significant under the boxes' covariances, its boxes are turned to face\n"
    "         along it (pedestrians by quarter turns, other classes by half turns), including its\n"
    "         sweeps before the motion showed. Each detection gets its track's id and the\n"
    "         probability that it faces the right way (0.5 where its track never moved measurably).\n"
    "         The folder's detections are held until its last sweep is done; not with --resume or\n"
    "         --shard, which split a sequence\n"
    "  --resume  skip the sweeps whose outputs an earlier run already finished\n"
    "  --shard I/N  take only this share of the folder's sweeps (0 <= I < N, by a hash of the file\n"
    "         name): N processes with I = 0..N-1 (a Slurm array, a Kubernetes indexed Job) split the\n"
    "         folder between them, each sweep to exactly one, whatever machine runs which\n"
    "  --jobs K  run K detectors side by side in this process, each with --threads threads\n"
    "  json   one object per detection: class, score, centre, heading, length, width, the four corners\n"
    "         (means), each corner's Laplace scales along and across the heading, the 5 x 5 covariance\n"
    "         of (x, y, heading, length, width) and the 6 x 6 pose covariance in ROS's\n"
    "         PoseWithCovariance layout (docs/uncertainty.md), direction_probability (that the heading\n"
    "         points to the front, not the back: 0.5 without --poses) and track (its id with --poses,\n"
    "         else null), plus the sweep's point counts\n"
    "  --proposals  every pixel's proposal before fusion (class, score, pixel, corners, the network's\n"
    "         scale, the index of the detection it ended in or -1) as JSON to FILE, or in folder mode\n"
    "         to FILE/NAME.json: for diagnosing the post-processing\n"
    "  --uncalibrated  the fused boxes and scales without the model's postprocess.calibration (what\n"
    "         lasernet-calibrate fits it on)\n"
    "  kitti  one KITTI label line per detection, its bottom H m below the LiDAR (--sensor-height,\n"
    "         default 1.73, KITTI's) and of a nominal height per class (LaserNet estimates none).\n"
    "         With --calib (a KITTI object-benchmark calib file: P2, R0_rect, Tr_velo_to_cam) the box\n"
    "         is placed in rectified camera 2 coordinates, its 2-D box is the projection of the part of\n"
    "         it in front of the camera clipped to the image (--image-size, default 1242x375, KITTI's),\n"
    "         and a detection with no part in the image is left out, as KITTI's evaluation counts it a\n"
    "         false positive (--keep-outside-image writes it with a 2-D box of -1); without --calib,\n"
    "         KITTI's nominal LiDAR-to-camera axis permutation and 2-D boxes of -1. rotation_y and\n"
    "         alpha follow the detection's heading\n"
    "  --precision  what the network computes in (default fp32); bf16 needs avx512_bf16 (AArch64:\n"
    "             bf16), int8 avx512_vnni (AArch64: dotprod) and a model calibrated by\n"
    "             lasernet-quantize\n"
    "  --calib  in folder mode a file for every sweep or a folder with NAME.txt for each (KITTI's calib)\n"
    "  --profile  print the milliseconds of each stage to stderr\n"
    "  --intensity-scale  divide float intensities in the sweep file by S, e.g. 255 for a driver that\n"
    "         writes 0-255 floats (default: the model's projection.intensity_scale, normally 1; 8- and\n"
    "         16-bit integer PCD intensities are always divided by their type's maximum)\n";

// More detectors than this in one process is a mistake: each holds the model's working buffers.
constexpr int kMaxJobs = 64;

int usage_error(const std::string& message) {
  std::fprintf(stderr, "lasernet-detect: %s\n%s", message.c_str(), kUsage);
  return 2;
}

// One sweep's detections and the counts of its points, held apart from the detector so that a
// sequence's detections can be oriented together before any is written (--poses).
struct SweepResult {
  std::vector<lasernet::detector::Detection> detections;
  lasernet::detector::ProjectionStats stats;
  std::size_t without_intensity = 0;
};

std::string json_text(const lasernet::detector::Detector& detector, const SweepResult& result, bool calibrated) {
  nlohmann::json out;
  out["detections"] = nlohmann::json::array();
  for (const auto& d : result.detections) {
    nlohmann::json j;
    j["class"] = detector.class_name(d.cls);
    j["score"] = d.score;
    j["center"] = {d.box.center_x, d.box.center_y};
    j["heading"] = d.box.heading;
    j["length"] = d.box.length;
    j["width"] = d.box.width;
    j["corners"] = nlohmann::json::array();
    j["corner_scales"] = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) {
      j["corners"].push_back({d.corners[2 * c], d.corners[2 * c + 1]});
      j["corner_scales"].push_back({d.corner_scales[2 * c], d.corner_scales[2 * c + 1]});
    }
    j["pixels"] = d.points;
    j["covariance"] = nlohmann::json::array();
    for (int r = 0; r < lasernet::detector::kBoxParameters; ++r) {
      nlohmann::json row = nlohmann::json::array();
      for (int c = 0; c < lasernet::detector::kBoxParameters; ++c)
        row.push_back(d.covariance[static_cast<std::size_t>(r * lasernet::detector::kBoxParameters + c)]);
      j["covariance"].push_back(row);
    }
    j["pose_covariance"] = lasernet::detector::pose_covariance(d, lasernet::detector::kUnknownPoseVariance);
    j["direction_probability"] = d.direction_probability;
    j["track"] = d.track >= 0 ? nlohmann::json(d.track) : nlohmann::json();
    out["detections"].push_back(j);
  }
  out["calibrated"] = calibrated;
  const auto& s = result.stats;
  out["points"] = {{"total", s.points},
                   {"projected", s.projected},
                   {"cells_filled", s.cells_filled},
                   {"dropped_not_finite", s.dropped_not_finite},
                   {"dropped_range", s.dropped_range},
                   {"dropped_outside_view", s.dropped_outside_view},
                   {"without_intensity", result.without_intensity}};
  return out.dump(2) + "\n";
}

// Every pixel's proposal of the last sweep, before fusion: what a diagnosis of the post-processing
// reads (lasernet-detect --proposals).
std::string proposals_text(const lasernet::detector::Detector& detector) {
  nlohmann::json out;
  out["proposals"] = nlohmann::json::array();
  const auto view = detector.proposals();
  const std::int64_t columns = detector.config().projection.columns;
  for (std::size_t i = 0; i < view.count; ++i) {
    const lasernet::detector::Proposal& p = view.proposals[i];
    nlohmann::json j;
    j["class"] = detector.class_name(p.cls);
    j["score"] = p.score;
    j["pixel"] = {p.cell / columns, p.cell % columns};
    j["corners"] = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) j["corners"].push_back({p.corners[2 * c], p.corners[2 * c + 1]});
    j["scale"] = p.decoded.sigma;
    j["detection"] = view.detection[i];
    out["proposals"].push_back(j);
  }
  return out.dump(1) + "\n";
}

std::string kitti_text(const lasernet::detector::Detector& detector, const SweepResult& result, double sensor_height,
                       const lasernet::tools::KittiCalibration* calibration, const lasernet::tools::KittiImage& image,
                       bool keep_outside_image) {
  std::string text;
  for (const auto& d : result.detections) {
    const std::string& name = detector.class_name(d.cls);
    if (calibration != nullptr && !keep_outside_image &&
        !lasernet::tools::kitti_image_box(d.box, sensor_height, lasernet::tools::kitti_object_height(name),
                                          *calibration, image))
      continue;
    text += lasernet::tools::kitti_label_line(name, d.score, d.box, sensor_height, calibration, image) + "\n";
  }
  return text;
}

struct Options {
  std::string model, input, output, format = "json", calibration_path, proposals, topic, poses;
  double sweep_period = 0.1;
  bool sweep_period_given = false;
  bool input_is_folder = false, input_is_bag = false;
  bool resume = false;
  lasernet::tools::Shard shard;
  bool sharded = false;
  int jobs = 1;
  int threads = 1;
  lasernet::engine::Precision precision = lasernet::engine::Precision::kFp32;
  bool profile = false;
  bool calibrated = true;
  lasernet::tools::KittiImage image;
  bool image_size_given = false, keep_outside_image = false;
  double sensor_height = 1.73;
  double intensity_scale = 0.0;  // 0: the model's
};

// False when --help was asked for (and printed). Throws std::invalid_argument naming the problem.
bool parse_options(int argc, char** argv, Options& o) {
  for (lasernet::tools::ArgumentReader arg(argc, argv,
                                           {"--profile", "--uncalibrated", "--resume", "--keep-outside-image"});
       arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--model")) {
      o.model = arg.value();
    } else if (arg.is("--input")) {
      o.input = arg.value();
    } else if (arg.is("--output")) {
      o.output = arg.value();
    } else if (arg.is("--format")) {
      o.format = arg.value();
      if (o.format != "json" && o.format != "kitti")
        throw std::invalid_argument("--format is json or kitti, not " + o.format);
    } else if (arg.is("--threads")) {
      o.threads = arg.as_positive_int();
    } else if (arg.is("--precision")) {
      o.precision = lasernet::engine::parse_precision(arg.value());
    } else if (arg.is("--sensor-height")) {
      o.sensor_height = arg.as_double();
    } else if (arg.is("--intensity-scale")) {
      o.intensity_scale = arg.as_double();
      if (!(o.intensity_scale >= 1e-6 && o.intensity_scale <= 1e6))
        throw std::invalid_argument("--intensity-scale must be in [1e-6, 1e6], found " + arg.value());
    } else if (arg.is("--calib")) {
      o.calibration_path = arg.value();
    } else if (arg.is("--image-size")) {
      o.image = lasernet::tools::parse_kitti_image_size(arg.value());
      o.image_size_given = true;
    } else if (arg.is("--keep-outside-image")) {
      o.keep_outside_image = true;
    } else if (arg.is("--profile")) {
      o.profile = true;
    } else if (arg.is("--poses")) {
      o.poses = arg.value();
    } else if (arg.is("--sweep-period")) {
      o.sweep_period = arg.as_double();
      o.sweep_period_given = true;
      if (!(o.sweep_period > 0.0 && o.sweep_period <= 3600.0))
        throw std::invalid_argument("--sweep-period is in seconds, above 0 and at most 3600, found " + arg.value());
    } else if (arg.is("--topic")) {
      o.topic = arg.value();
    } else if (arg.is("--proposals")) {
      o.proposals = arg.value();
    } else if (arg.is("--uncalibrated")) {
      o.calibrated = false;
    } else if (arg.is("--resume")) {
      o.resume = true;
    } else if (arg.is("--shard")) {
      o.shard = lasernet::tools::parse_shard(arg.value());
      o.sharded = true;
    } else if (arg.is("--jobs")) {
      o.jobs = arg.as_positive_int();
      if (o.jobs > kMaxJobs)
        throw std::invalid_argument("--jobs must be 1 to " + std::to_string(kMaxJobs) + ", found " + arg.value());
    } else {
      arg.reject();
    }
  }
  if (o.model.empty() || o.input.empty()) throw std::invalid_argument("--model and --input are required");
  if (!o.calibration_path.empty() && o.format != "kitti") throw std::invalid_argument("--calib needs --format kitti");
  if ((o.image_size_given || o.keep_outside_image) && o.calibration_path.empty())
    throw std::invalid_argument(std::string(o.image_size_given ? "--image-size" : "--keep-outside-image") +
                                " needs --calib: without a camera there is no image");
  if (o.sweep_period_given && o.poses.empty()) throw std::invalid_argument("--sweep-period needs --poses");
  std::error_code ec;
  o.input_is_folder = std::filesystem::is_directory(o.input, ec);
  if (!o.poses.empty()) {
    if (!o.input_is_folder)
      throw std::invalid_argument("--poses needs a folder --input (one sequence's sweeps); " + o.input + " is not one");
    if (o.resume || o.sharded)
      throw std::invalid_argument(std::string(o.resume ? "--resume" : "--shard") +
                                  " cannot go with --poses: a sequence's directions come from all of its sweeps");
  }
  o.input_is_bag = !o.input_is_folder && std::filesystem::path(o.input).extension() == ".bag";
  if (o.input_is_bag) {
    if (o.topic.empty())
      throw std::invalid_argument("--input " + o.input + " is a bag: name its PointCloud2 topic with --topic");
    if (o.output.empty())
      throw std::invalid_argument("--input " + o.input + " is a bag: name the folder for the detections with --output");
    if (o.resume || o.sharded || o.jobs > 1 || !o.calibration_path.empty() || !o.proposals.empty())
      throw std::invalid_argument(
          "--resume, --shard, --jobs, --calib and --proposals take a folder or a sweep, not a bag");
    return true;
  }
  if (!o.topic.empty()) throw std::invalid_argument("--topic needs a bag --input (FILE.bag)");
  if (o.input_is_folder) {
    if (o.output.empty())
      throw std::invalid_argument("--input " + o.input +
                                  " is a folder: name the folder for the detections with --output");
  } else if (o.resume || o.sharded || o.jobs > 1) {
    throw std::invalid_argument(std::string(o.resume    ? "--resume"
                                            : o.sharded ? "--shard"
                                                        : "--jobs") +
                                " needs a folder --input; " + o.input + " is one sweep");
  } else if (!o.calibration_path.empty() && std::filesystem::is_directory(o.calibration_path, ec)) {
    throw std::invalid_argument("--calib " + o.calibration_path + " is a folder, which only a folder --input takes");
  }
  return true;
}

// The sweeps of a folder --input, sorted by name so runs list them alike.
std::vector<std::filesystem::path> sweeps_in(const std::string& folder) {
  std::vector<std::filesystem::path> sweeps;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    const std::string extension = entry.path().extension().string();
    if ((extension == ".bin" || extension == ".pcd") && entry.is_regular_file()) sweeps.push_back(entry.path());
  }
  std::sort(sweeps.begin(), sweeps.end());
  if (sweeps.empty()) throw std::runtime_error(folder + ": no .bin or .pcd sweeps in this folder");
  return sweeps;
}

class SweepRunner {
 public:
  explicit SweepRunner(const Options& o) : options_(o) {
    lasernet::detector::DetectorOptions detector_options;
    detector_options.threads = o.threads;
    detector_options.precision = o.precision;
    detector_options.calibrated = o.calibrated;
    const lasernet::detector::Status status = lasernet::detector::Detector::open(o.model, detector_options, detector_);
    if (!status.ok) throw std::runtime_error(status.message);
    read_options_.float_intensity_scale =
        o.intensity_scale > 0.0 ? o.intensity_scale : detector_->config().projection.intensity_scale;
  }

  // The detections of one sweep as the chosen format's text (KITTI boxes placed by `calibration`
  // where given); throws naming the problem.
  std::string detect(const std::string& sweep, const lasernet::tools::KittiCalibration* calibration) {
    return text(run(sweep), calibration);
  }

  // The detections of one sweep; throws naming the problem.
  SweepResult run(const std::string& sweep) {
    const lasernet::detector::PointCloud cloud = lasernet::detector::read_point_cloud(sweep, read_options_);
    return run_points({cloud.points.data(), cloud.points.size()}, sweep, cloud.without_intensity);
  }

  // The same for points already read (a bag's cloud); `what` names them in errors and profiles.
  SweepResult run_points(lasernet::detector::CloudPoints points, const std::string& what,
                         std::size_t without_intensity = 0) {
    const lasernet::detector::Status status = detector_->detect(points.data, points.count);
    if (!status.ok) throw std::runtime_error(what + ": " + status.message);
    if (options_.profile) {
      const auto& t = detector_->times();
      std::fprintf(stderr,
                   "%s%sprojection %.2f ms, network %.2f ms, decoding %.2f ms, clustering %.2f ms, nms %.2f ms, "
                   "total %.2f ms (%d thread(s))\n",
                   // A folder's profile lines say which sweep they time.
                   options_.input_is_folder || options_.input_is_bag ? what.c_str() : "",
                   options_.input_is_folder || options_.input_is_bag ? ": " : "", t.projection, t.network, t.decoding,
                   t.clustering, t.nms, t.total(), options_.threads);
    }
    return {detector_->detections(), detector_->stats(), without_intensity};
  }

  // A sweep's detections as the chosen format's text.
  std::string text(const SweepResult& result, const lasernet::tools::KittiCalibration* calibration) const {
    if (options_.format == "json")
      return json_text(*detector_, result, options_.calibrated && detector_->config().postprocess.has_calibration);
    return kitti_text(*detector_, result, options_.sensor_height, calibration, options_.image,
                      options_.keep_outside_image);
  }

  const std::vector<std::string>& class_names() const { return detector_->config().classes; }

  std::string proposals() const { return proposals_text(*detector_); }
  double float_intensity_scale() const { return read_options_.float_intensity_scale; }

 private:
  const Options& options_;
  std::unique_ptr<lasernet::detector::Detector> detector_;
  lasernet::detector::PointCloudOptions read_options_;
};

// One sweep: its detections to standard output or --output. Throws the message to show.
void detect_one(const Options& o) {
  lasernet::tools::KittiCalibration calibration;
  if (!o.calibration_path.empty()) calibration = lasernet::tools::read_kitti_calibration(o.calibration_path);
  SweepRunner runner(o);
  const std::string text = runner.detect(o.input, o.calibration_path.empty() ? nullptr : &calibration);
  if (o.output.empty())
    std::fputs(text.c_str(), stdout);
  else
    lasernet::tools::write_text_file(o.output, text);
  if (!o.proposals.empty()) lasernet::tools::write_text_file(o.proposals, runner.proposals());
}

// Every cloud of a bag's topic: its detections in --output, named by its stamp. Throws the message
// to show; returns the exit status.
int detect_bag(const Options& o) {
#if defined(LASERNET_WITH_BAGS)
  SweepRunner runner(o);
  std::filesystem::create_directories(o.output);
  const std::string extension = o.format == "json" ? ".json" : ".txt";
  std::size_t written = 0, skipped = 0;
  lasernet::tools::for_each_bag_cloud(
      o.input, o.topic, runner.float_intensity_scale(),
      [&](lasernet::tools::BagCloud& cloud) {
        const std::string text =
            runner.text(runner.run_points(cloud.points, o.input + " " + cloud.stamp_name), nullptr);
        lasernet::tools::write_text_file((std::filesystem::path(o.output) / (cloud.stamp_name + extension)).string(),
                                         text);
        ++written;
      },
      [&](const std::string& stamp, const std::string& reason) {
        std::fprintf(stderr, "lasernet-detect: %s: the cloud of %s skipped: %s\n", o.input.c_str(), stamp.c_str(),
                     reason.c_str());
        ++skipped;
      });
  std::fprintf(stderr, "lasernet-detect: %zu clouds of %s on %s: %zu written to %s, %zu skipped\n", written + skipped,
               o.input.c_str(), o.topic.c_str(), written, o.output.c_str(), skipped);
  return skipped > 0 ? 1 : 0;
#else
  throw std::runtime_error("--input " + o.input +
                           ": this lasernet-detect reads no bags, it was built without ROS (-DLASERNET_ROS; "
                           "tools/scripts/install-deps.sh installs roscpp and rosbag)");
#endif
}

// The signal that asked a folder run to stop (0: none). Workers read it between sweeps; a second
// signal kills at once (SA_RESETHAND), for a user who will not wait for the sweep in hand.
volatile std::sig_atomic_t stop_signal = 0;

extern "C" void request_stop(int signal) { stop_signal = signal; }

void install_stop_handlers() {
  struct sigaction action {};
  action.sa_handler = request_stop;
  action.sa_flags = SA_RESETHAND | SA_RESTART;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

// One sweep of a folder run and where its outputs go.
struct FolderItem {
  std::filesystem::path sweep;
  std::string detections, proposals;    // proposals empty unless --proposals
  lasernet::detector::PosedSweep pose;  // with --poses
};

// The outputs of a folder run on stderr: errors, the progress line (on a terminal, redrawn in
// place at most a few times a second) and the summary. Called from every job, hence the lock.
class FolderReport {
 public:
  FolderReport(std::size_t total) : total_(total), terminal_(::isatty(STDERR_FILENO) == 1) {}

  void error(const std::string& message) {
    const std::lock_guard<std::mutex> lock(mutex_);
    clear_line();
    std::fprintf(stderr, "lasernet-detect: error: %s\n", message.c_str());
    draw(true);
  }

  void finished(bool ok) {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++done_;
    if (!ok) ++failed_;
    draw(done_ == total_);
  }

  std::size_t done() const { return done_; }
  std::size_t failed() const { return failed_; }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

  void close() {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (terminal_ && drawn_) std::fputc('\n', stderr);
    drawn_ = false;
  }

 private:
  using Clock = std::chrono::steady_clock;
  static constexpr std::chrono::milliseconds kRedrawEvery{250};

  void clear_line() {
    if (terminal_ && drawn_) std::fputs("\r\033[K", stderr);
  }

  void draw(bool now) {
    if (!terminal_) return;
    const Clock::time_point t = Clock::now();
    if (!now && drawn_ && t - last_draw_ < kRedrawEvery) return;
    std::fprintf(stderr, "\r\033[Klasernet-detect: %s",
                 lasernet::tools::progress_line(done_, total_, failed_, elapsed()).c_str());
    std::fflush(stderr);
    drawn_ = true;
    last_draw_ = t;
  }

  std::mutex mutex_;
  const std::size_t total_;
  const bool terminal_;
  const Clock::time_point start_ = Clock::now();
  Clock::time_point last_draw_;
  std::size_t done_ = 0, failed_ = 0;
  bool drawn_ = false;
};

// The folder's sweeps this run takes: its shard's, less those an earlier run finished (--resume).
std::vector<FolderItem> folder_items(const Options& o, std::size_t& in_folder, std::size_t& already_complete) {
  const std::vector<std::filesystem::path> sweeps = sweeps_in(o.input);
  in_folder = sweeps.size();
  already_complete = 0;
  const char* extension = o.format == "json" ? ".json" : ".txt";
  std::vector<FolderItem> items;
  for (const auto& sweep : sweeps) {
    if (o.sharded && !lasernet::tools::in_shard(sweep.filename().string(), o.shard)) continue;
    const std::string stem = sweep.stem().string();
    FolderItem item{sweep, (std::filesystem::path(o.output) / (stem + extension)).string(), "", {}};
    if (!o.proposals.empty()) item.proposals = (std::filesystem::path(o.proposals) / (stem + ".json")).string();
    if (o.resume && lasernet::tools::output_is_complete(item.detections, o.format == "json") &&
        (item.proposals.empty() || lasernet::tools::output_is_complete(item.proposals, false))) {
      ++already_complete;
      continue;
    }
    items.push_back(std::move(item));
  }
  return items;
}

// With --poses, each sweep's line of the poses file, by the index its file name gives; the items
// in the order of their times. Throws naming a sweep the file has no pose for.
void attach_poses(const Options& o, std::vector<FolderItem>& items) {
  const std::vector<lasernet::detector::PosedSweep> poses =
      lasernet::detector::read_sensor_poses(o.poses, o.sweep_period);
  for (FolderItem& item : items) {
    const std::string stem = item.sweep.stem().string();
    const bool numeric =
        !stem.empty() && stem.size() <= 15 && stem.find_first_not_of("0123456789") == std::string::npos;
    if (!numeric)
      throw std::runtime_error(item.sweep.string() +
                               ": with --poses a sweep's file name is its index (000042.bin), not '" + stem + "'");
    const std::int64_t index = std::stoll(stem);
    const auto it =
        std::lower_bound(poses.begin(), poses.end(), index,
                         [](const lasernet::detector::PosedSweep& p, std::int64_t i) { return p.index < i; });
    if (it == poses.end() || it->index != index)
      throw std::runtime_error(o.poses + ": no pose for sweep " + std::to_string(index) + " (" + item.sweep.string() +
                               ")");
    item.pose = *it;
  }
  std::sort(items.begin(), items.end(),
            [](const FolderItem& a, const FolderItem& b) { return a.pose.index < b.pose.index; });
}

// The sequence's detections turned to face the way their tracks move (--poses).
void orient_by_motion(std::vector<std::optional<SweepResult>>& results, const std::vector<FolderItem>& items,
                      const std::vector<std::string>& class_names) {
  std::vector<std::vector<lasernet::detector::Detection>> sweeps;
  std::vector<lasernet::detector::SensorPose> poses;
  std::vector<double> times;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (!results[i]) continue;
    sweeps.push_back(std::move(results[i]->detections));
    poses.push_back(items[i].pose.pose);
    times.push_back(items[i].pose.time);
  }
  lasernet::detector::orient_sequence(sweeps, poses, times, lasernet::detector::motion_direction_config(class_names));
  std::size_t next = 0;
  for (auto& result : results)
    if (result) result->detections = std::move(sweeps[next++]);
}

// Every sweep of a folder (its shard, what --resume leaves) through --jobs detectors, each loaded and
// planned once, which is most of a single sweep's time; a sweep that fails is reported and skipped.
// Returns the exit status: 0, 1 when a sweep failed, 128 + the signal that stopped the run.
int detect_folder(const Options& o) {
  std::size_t in_folder = 0, already_complete = 0;
  std::vector<FolderItem> items = folder_items(o, in_folder, already_complete);
  const bool by_motion = !o.poses.empty();
  if (by_motion) attach_poses(o, items);
  // With --poses, each sweep's detections until the sequence is done.
  std::vector<std::optional<SweepResult>> held(by_motion ? items.size() : 0);
  std::filesystem::create_directories(o.output);
  if (!o.proposals.empty()) std::filesystem::create_directories(o.proposals);
  lasernet::model_io::remove_stale_temporary_files(o.output);
  if (!o.proposals.empty()) lasernet::model_io::remove_stale_temporary_files(o.proposals);
  const bool calibration_per_sweep = !o.calibration_path.empty() && std::filesystem::is_directory(o.calibration_path);
  // One calibration file for every sweep is read once.
  lasernet::tools::KittiCalibration shared_calibration;
  if (!o.calibration_path.empty() && !calibration_per_sweep)
    shared_calibration = lasernet::tools::read_kitti_calibration(o.calibration_path);
  std::vector<std::unique_ptr<SweepRunner>> runners;
  const int jobs =
      static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(o.jobs), std::max<std::size_t>(items.size(), 1)));
  for (int j = 0; j < jobs; ++j) runners.push_back(std::make_unique<SweepRunner>(o));

  // A sweep's own calibration file where --calib is a folder (read before the sweep is run, so that
  // a bad one costs no detection), and what its KITTI boxes are placed with: none, the shared file
  // or that own one.
  const auto own_calibration_of = [&](const FolderItem& item) {
    return calibration_per_sweep
               ? lasernet::tools::read_kitti_calibration(
                     (std::filesystem::path(o.calibration_path) / (item.sweep.stem().string() + ".txt")).string())
               : lasernet::tools::KittiCalibration{};
  };
  const auto placed_with =
      [&](const lasernet::tools::KittiCalibration& own) -> const lasernet::tools::KittiCalibration* {
    if (o.calibration_path.empty()) return nullptr;
    return calibration_per_sweep ? &own : &shared_calibration;
  };
  // With --poses and a --calib folder, each held sweep's own calibration until it is written.
  std::vector<lasernet::tools::KittiCalibration> held_calibrations(by_motion && calibration_per_sweep ? items.size()
                                                                                                      : 0);

  install_stop_handlers();
  FolderReport report(items.size());
  std::atomic<std::size_t> next{0};
  const auto work = [&](SweepRunner& runner) {
    while (stop_signal == 0) {
      const std::size_t i = next++;
      if (i >= items.size()) return;
      const FolderItem& item = items[i];
      try {
        lasernet::tools::KittiCalibration own_calibration = own_calibration_of(item);
        SweepResult result = runner.run(item.sweep.string());
        // Proposals first: a finished detections file then vouches for both (--resume).
        if (!item.proposals.empty()) lasernet::tools::write_text_file(item.proposals, runner.proposals());
        if (by_motion) {
          held[i] = std::move(result);
          if (calibration_per_sweep) held_calibrations[i] = std::move(own_calibration);
        } else {
          lasernet::tools::write_text_file(item.detections, runner.text(result, placed_with(own_calibration)));
          report.finished(true);
        }
      } catch (const std::exception& e) {
        report.error(e.what());
        report.finished(false);
      }
    }
  };
  std::vector<std::thread> others;
  for (int j = 1; j < jobs; ++j) others.emplace_back(work, std::ref(*runners[static_cast<std::size_t>(j)]));
  work(*runners[0]);
  for (auto& t : others) t.join();
  if (by_motion) {
    // The sweeps done so far (all of them unless a signal stopped the run), oriented together.
    orient_by_motion(held, items, runners[0]->class_names());
    for (std::size_t i = 0; i < items.size(); ++i) {
      if (!held[i]) continue;
      try {
        const lasernet::tools::KittiCalibration* calibration =
            placed_with(calibration_per_sweep ? held_calibrations[i] : shared_calibration);
        lasernet::tools::write_text_file(items[i].detections, runners[0]->text(*held[i], calibration));
        report.finished(true);
      } catch (const std::exception& e) {
        report.error(e.what());
        report.finished(false);
      }
    }
  }
  report.close();

  const double seconds = report.elapsed();
  std::string scope = o.input;
  if (o.sharded)
    scope = "shard " + std::to_string(o.shard.index) + "/" + std::to_string(o.shard.count) + " of " + o.input + " (" +
            std::to_string(items.size() + already_complete) + " of its " + std::to_string(in_folder) + " sweeps)";
  std::fprintf(stderr,
               "lasernet-detect: %zu of %zu sweeps of %s done in %.1f s (%.2f sweeps/s, %d job(s) x %d thread(s)): "
               "%zu written to %s, %zu failed, %zu already complete\n",
               report.done(), items.size(), scope.c_str(), seconds,
               seconds > 0.0 ? static_cast<double>(report.done()) / seconds : 0.0, jobs, o.threads,
               report.done() - report.failed(), o.output.c_str(), report.failed(), already_complete);
  if (stop_signal != 0) {
    std::fprintf(stderr, "lasernet-detect: stopped by %s with %zu sweeps left; %s\n",
                 stop_signal == SIGINT ? "SIGINT" : "SIGTERM", items.size() - report.done(),
                 by_motion ? "the written ones were oriented by the sweeps done; run the sequence again whole"
                           : "--resume finishes them");
    return 128 + stop_signal;
  }
  if (report.failed() > 0) {
    std::fprintf(stderr, "lasernet-detect: %zu of %zu sweeps in %s failed; the others' detections are in %s\n",
                 report.failed(), items.size(), o.input.c_str(), o.output.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    return usage_error(e.what());
  }
  try {
    if (options.input_is_folder) return detect_folder(options);
    if (options.input_is_bag) return detect_bag(options);
    detect_one(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-detect: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-detect");
}
