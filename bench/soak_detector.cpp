// lasernet_soak: many consecutive sweeps through one detector, for latency percentiles and to show
// that resident memory does not grow.
//   lasernet_soak [--model M.lnw] [--sweeps N] [--threads T]
// Without --model it builds a small random-weight LaserNet (32 x 256, widths 8-16) so that 10,000
// sweeps take minutes, not hours; the sweep is ray-cast and each one drops a different 0-10% of
// its points, so the pipeline sees varying inputs.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "lasernet/detector/detector.h"
#include "random_model.h"
#include "synthetic_sweep.h"

namespace {

long resident_kib(const char* field) {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind(field, 0) == 0) return std::atol(line.c_str() + std::strlen(field));
  return -1;
}

std::string small_model() {
  const std::string config = R"({"input": {"channels": 5, "height": 32, "width": 256},
    "modules": {"1a": {"width": 8, "blocks": 1}, "2a": {"width": 8, "blocks": 1}, "3a": {"width": 16, "blocks": 1},
                "1b": {"width": 8, "blocks": 1}, "2b": {"width": 16, "blocks": 1}, "1c": {"width": 16, "blocks": 1}},
    "downsample_stride": [1, 2], "upsample_kernel": [1, 4],
    "head": {"classes": ["vehicle", "bike", "pedestrian"], "components": [3, 1, 1]},
    "postprocess": {"score_threshold": 0.2}})";
  const std::string path = "/tmp/lasernet_soak_small.lnw";
  lasernet::bench::write_random_model(config, path, 5);
  return path;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model;
  int sweeps = 10000, threads = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--model")
      model = argv[i + 1];
    else if (arg == "--sweeps")
      sweeps = std::max(1, std::atoi(argv[i + 1]));
    else if (arg == "--threads")
      threads = std::max(1, std::atoi(argv[i + 1]));
    else {
      std::fprintf(stderr, "usage: lasernet_soak [--model M.lnw] [--sweeps N] [--threads T]\n");
      return 2;
    }
  }
  if (model.empty()) model = small_model();
  lasernet::detector::Detector detector = lasernet::detector::Detector::load(model, {threads});
  const std::vector<lasernet::detector::Point> full = lasernet::detector::testing::synthetic_sweep(3000);
  std::vector<lasernet::detector::Point> sweep(full.size());
  std::vector<double> latency(static_cast<std::size_t>(sweeps));
  std::mt19937 rng(9);
  long rss_start = 0;
  std::size_t detections = 0;
  for (int s = 0; s < sweeps; ++s) {
    // Drop a random 0-10% of the points, in place, without allocating.
    const std::uint32_t keep_below = static_cast<std::uint32_t>(0xFFFFFFFFu * (1.0 - 0.1 * (rng() % 1000) / 1000.0));
    std::size_t n = 0;
    for (const auto& p : full)
      if (rng() <= keep_below) sweep[n++] = p;
    const auto start = std::chrono::steady_clock::now();
    const auto status = detector.detect(sweep.data(), n);
    latency[static_cast<std::size_t>(s)] =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (!status.ok) {
      std::fprintf(stderr, "sweep %d: %s\n", s, status.message.c_str());
      return 1;
    }
    detections += detector.detections().size();
    if (s == std::min(99, sweeps - 1)) rss_start = resident_kib("VmRSS:");
  }
  const long rss_end = resident_kib("VmRSS:"), rss_peak = resident_kib("VmHWM:");
  std::vector<double> sorted = latency;
  std::sort(sorted.begin(), sorted.end());
  auto pct = [&](double q) { return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * sorted.size()))]; };
  std::printf("%d sweeps of %zu points max, %d thread(s), model %s\n", sweeps, full.size(), threads, model.c_str());
  std::printf("latency ms: p50 %.2f  p99 %.2f  max %.2f  (mean detections %.1f)\n", pct(0.5), pct(0.99), sorted.back(),
              static_cast<double>(detections) / sweeps);
  std::printf("resident memory: %ld KiB after sweep 100, %ld KiB at the end (peak %ld KiB)\n", rss_start, rss_end,
              rss_peak);
  return 0;
}
