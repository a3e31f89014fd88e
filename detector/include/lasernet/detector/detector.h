#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/postprocess.h"
#include "lasernet/detector/range_image.h"
#include "lasernet/engine/network.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::detector {

// The largest sweep a detector takes unless told otherwise: an HDL-64E gives about 130k points a
// turn, so this holds several merged sensors. The C API allocates its point buffer for it.
inline constexpr std::size_t kDefaultMaxPoints = 1000000;
// The most max_points may be set to: 4 GiB of points, beyond any sweep (docs/limits.md).
inline constexpr std::size_t kMaxPointsLimit = std::size_t{1} << 28;

struct DetectorOptions {
  int threads = 1;  // OpenMP threads of the network; the caller's choice, 1 to engine::kMaxThreads
  // Larger sweeps are refused with a status naming both counts; at most kMaxPointsLimit.
  std::size_t max_points = kDefaultMaxPoints;
  // What the network computes in (engine::Precision): bf16 about halves its latency where the CPU
  // has AVX512-BF16 (AArch64: bf16), int8 quarters it where it has AVX512-VNNI (AArch64: dotprod) and the model file
  // carries activation scales (lasernet-quantize); load() refuses either by name where it cannot run.
  engine::Precision precision = engine::Precision::kFp32;
  // Whether detections go through the model's postprocess.calibration (range offset and scale
  // maps); false gives the fused boxes and scales as they are, which lasernet-calibrate fits on.
  bool calibrated = true;
  // The least score a detection keeps, in [0, 1]; negative: the model's postprocess.min_detection_score.
  double min_detection_score = -1;
};

// Milliseconds of each stage of the last detect().
struct StageTimes {
  double projection = 0, network = 0, decoding = 0, clustering = 0, nms = 0;
  double total() const { return projection + network + decoding + clustering + nms; }
};

// What went wrong, for callers that must not see exceptions (the vehicle's host process).
struct Status {
  bool ok = true;
  std::string message;
};

// A LaserNet detector: one sweep of points in, objects with Laplace-distributed corners out.
// Everything is allocated by load(); detect() allocates nothing once the detections vector has
// reached capacity (reserved for max_detections at load). Not thread-safe: one per caller thread.
class Detector {
 public:
  // Throws model_io::FormatError or std::invalid_argument on a bad file or configuration.
  static Detector load(const std::string& model_path, const DetectorOptions& options = {});
  static Detector from_weights(model_io::WeightFile weights, const DetectorOptions& options = {});
  // The same without exceptions.
  static Status open(const std::string& model_path, const DetectorOptions& options, std::unique_ptr<Detector>& out);

  Detector(Detector&&) noexcept;
  Detector& operator=(Detector&&) noexcept;
  ~Detector();

  // Points in the sensor frame (x forward, y left, z up, metres). NaN or infinite points and points
  // outside the configured field of view or range are dropped and counted in stats(); an empty
  // sweep gives no detections. Never throws.
  Status detect(const Point* points, std::size_t count);

  const std::vector<Detection>& detections() const;
  // The last sweep's per-pixel proposals, before fusion (their scales are the network's own), and
  // for each the index into detections() of the detection it was fused into, or -1 where its
  // cluster fell below min_detection_score or to NMS. What a diagnosis of the fusion reads.
  struct Proposals {
    const Proposal* proposals = nullptr;
    const std::int32_t* detection = nullptr;
    std::size_t count = 0;
  };
  Proposals proposals() const;
  const ProjectionStats& stats() const;
  const StageTimes& times() const;
  const DetectorConfig& config() const;
  const std::string& class_name(std::int32_t cls) const;

 private:
  struct Impl;
  explicit Detector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lasernet::detector
