#include "lasernet/detector/detector.h"

#include <chrono>
#include <exception>
#include <stdexcept>

#include "lasernet/detector/head_decoder.h"
#include "lasernet/detector/mean_shift.h"
#include "lasernet/engine/network.h"

namespace lasernet::detector {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point& start) {
  const Clock::time_point now = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - start).count();
  start = now;
  return ms;
}

}  // namespace

struct Detector::Impl {
  DetectorOptions options;
  engine::Network network;
  DetectorConfig config;
  HeadLayout layout;
  RangeImage image;
  MeanShift mean_shift;
  std::vector<float> head;
  std::vector<Proposal> proposals;
  // Per class: the proposals' centres and cluster ids; then members grouped by cluster.
  std::vector<float> centre_x, centre_y;
  std::vector<std::int32_t> of_class, cluster_of, cluster_start, members, fill;
  std::vector<Detection> candidates, detections;
  std::vector<std::int32_t> order, kept;
  // Which candidate each proposal was fused into, which eligible candidate each candidate became
  // (-1: below min_detection_score), which detection each eligible one became (-1: suppressed),
  // and so which detection each proposal ended in.
  std::vector<std::int32_t> candidate_of_proposal, eligible_of_candidate, detection_of_eligible, detection_of_proposal;
  std::size_t proposal_count = 0;
  ProjectionStats stats;
  StageTimes times;

  Impl(engine::Network net, const DetectorOptions& o)
      : options(o),
        network(prepared(std::move(net), o.threads)),
        config(parse_detector_config(network.config().json, "model")),
        layout(config.components),
        image(config.projection),
        mean_shift(cells()) {
    if (o.min_detection_score >= 0) config.postprocess.min_detection_score = o.min_detection_score;
    const std::size_t n = cells();
    head.resize(static_cast<std::size_t>(network.output_channels()) * n);
    proposals.resize(n);
    centre_x.resize(n);
    centre_y.resize(n);
    of_class.resize(n);
    cluster_of.resize(n);
    cluster_start.resize(n + 1);
    members.resize(n);
    fill.resize(n);
    candidates.resize(n);
    order.resize(n);
    kept.resize(n);
    candidate_of_proposal.resize(n);
    eligible_of_candidate.resize(n);
    detection_of_eligible.resize(n);
    detection_of_proposal.resize(n);
    detections.reserve(static_cast<std::size_t>(config.postprocess.max_detections));
  }

  // Prepared first, before any buffer of the detector's own: the engine refuses a size that would
  // not fit in memory before allocating, and the range image's rows and columns are the model's.
  static engine::Network prepared(engine::Network net, int threads) {
    net.prepare(net.config().input_height, net.config().input_width, threads);
    return net;
  }

  std::size_t cells() const { return static_cast<std::size_t>(config.projection.rows * config.projection.columns); }

  void detect(const Point* points, std::size_t count) {
    detections.clear();
    proposal_count = 0;
    Clock::time_point t = Clock::now();
    stats = image.project(points, count);
    times.projection = ms_since(t);
    network.run(image.image(), head.data(), options.threads);
    times.network = ms_since(t);
    const std::size_t n = decode_proposals(layout, head.data(), image, points,
                                           static_cast<float>(config.postprocess.score_threshold), proposals.data());
    times.decoding = ms_since(t);
    proposal_count = n;

    std::size_t candidate_count = 0;
    for (std::int32_t cls = 0; cls < layout.classes(); ++cls) {
      std::size_t m = 0;
      for (std::size_t i = 0; i < n; ++i)
        if (proposals[i].cls == cls) {
          of_class[m] = static_cast<std::int32_t>(i);
          centre_x[m] = proposals[i].decoded.box.center_x;
          centre_y[m] = proposals[i].decoded.box.center_y;
          ++m;
        }
      if (m == 0) continue;
      const std::size_t clusters =
          mean_shift.cluster(config.postprocess.class_mean_shift[static_cast<std::size_t>(cls)], centre_x.data(),
                             centre_y.data(), m, cluster_of.data());
      // Counting sort of the class's proposals by cluster.
      std::fill(cluster_start.begin(), cluster_start.begin() + static_cast<std::ptrdiff_t>(clusters + 1), 0);
      for (std::size_t i = 0; i < m; ++i) ++cluster_start[static_cast<std::size_t>(cluster_of[i]) + 1];
      for (std::size_t c = 0; c < clusters; ++c) cluster_start[c + 1] += cluster_start[c];
      for (std::size_t c = 0; c < clusters; ++c) fill[c] = cluster_start[c];
      for (std::size_t i = 0; i < m; ++i) members[static_cast<std::size_t>(fill[cluster_of[i]]++)] = of_class[i];
      for (std::size_t c = 0; c < clusters; ++c) {
        const std::size_t size = static_cast<std::size_t>(cluster_start[c + 1] - cluster_start[c]);
        for (std::size_t j = 0; j < size; ++j)
          candidate_of_proposal[static_cast<std::size_t>(members[static_cast<std::size_t>(cluster_start[c]) + j])] =
              static_cast<std::int32_t>(candidate_count);
        Detection& fused = candidates[candidate_count++] =
            fuse_cluster(proposals.data(), members.data() + cluster_start[c], size, config.postprocess.scale_fusion);
        if (options.calibrated)
          calibrate_detection(config.postprocess.class_calibration[static_cast<std::size_t>(cls)], fused);
      }
    }
    times.clustering = ms_since(t);

    std::size_t eligible = 0;
    for (std::size_t i = 0; i < candidate_count; ++i) {
      const bool keep = candidates[i].score >= config.postprocess.min_detection_score;
      eligible_of_candidate[i] = keep ? static_cast<std::int32_t>(eligible) : -1;
      if (keep) candidates[eligible++] = candidates[i];
    }
    const std::size_t survivors =
        adaptive_nms(config.postprocess.nms, candidates.data(), eligible,
                     static_cast<std::size_t>(config.postprocess.max_detections), order.data(), kept.data());
    std::fill(detection_of_eligible.begin(), detection_of_eligible.begin() + static_cast<std::ptrdiff_t>(eligible), -1);
    for (std::size_t k = 0; k < survivors; ++k) {
      detections.push_back(candidates[kept[k]]);
      detection_of_eligible[static_cast<std::size_t>(kept[k])] = static_cast<std::int32_t>(k);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::int32_t e = eligible_of_candidate[static_cast<std::size_t>(candidate_of_proposal[i])];
      detection_of_proposal[i] = e < 0 ? -1 : detection_of_eligible[static_cast<std::size_t>(e)];
    }
    times.nms = ms_since(t);
  }
};

Detector Detector::load(const std::string& model_path, const DetectorOptions& options) {
  return from_weights(model_io::WeightFile::open(model_path), options);
}

Detector Detector::from_weights(model_io::WeightFile weights, const DetectorOptions& options) {
  if (options.threads < 1 || options.threads > engine::kMaxThreads)
    throw std::invalid_argument("detector: threads must be 1 to " + std::to_string(engine::kMaxThreads) + ", got " +
                                std::to_string(options.threads));
  if (options.max_points < 1 || options.max_points > kMaxPointsLimit)
    throw std::invalid_argument("detector: max_points must be 1 to " + std::to_string(kMaxPointsLimit) + ", got " +
                                std::to_string(options.max_points));
  if (!(options.min_detection_score < 0 || options.min_detection_score <= 1))
    throw std::invalid_argument(
        "detector: min_detection_score must be a probability in [0, 1] (or negative: the "
        "model's), got " +
        std::to_string(options.min_detection_score));
  engine::GraphOptions network_options;
  network_options.precision = options.precision;
  return Detector(std::make_unique<Impl>(engine::Network::from_weights(std::move(weights), network_options), options));
}

Status Detector::open(const std::string& model_path, const DetectorOptions& options, std::unique_ptr<Detector>& out) {
  try {
    out = std::make_unique<Detector>(load(model_path, options));
    return {};
  } catch (const std::exception& e) {
    return {false, e.what()};
  }
}

Detector::Detector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;
Detector::~Detector() = default;

Status Detector::detect(const Point* points, std::size_t count) {
  if (points == nullptr && count > 0) return {false, "detect: points is null but count is " + std::to_string(count)};
  if (count > impl_->options.max_points) {
    impl_->detections.clear();
    impl_->proposal_count = 0;
    return {false, "detect: the sweep has " + std::to_string(count) + " points, more than the configured maximum of " +
                       std::to_string(impl_->options.max_points)};
  }
  try {
    impl_->detect(points, count);
    return {};
  } catch (const std::exception& e) {
    impl_->detections.clear();
    impl_->proposal_count = 0;
    return {false, e.what()};
  }
}

const std::vector<Detection>& Detector::detections() const { return impl_->detections; }
Detector::Proposals Detector::proposals() const {
  return {impl_->proposals.data(), impl_->detection_of_proposal.data(), impl_->proposal_count};
}
const ProjectionStats& Detector::stats() const { return impl_->stats; }
const StageTimes& Detector::times() const { return impl_->times; }
const DetectorConfig& Detector::config() const { return impl_->config; }
const std::string& Detector::class_name(std::int32_t cls) const {
  return impl_->config.classes.at(static_cast<std::size_t>(cls));
}

}  // namespace lasernet::detector
