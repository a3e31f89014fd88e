// lasernet_bench_sweep: latency per sweep of the whole detector (projection, network, decoding,
// clustering, NMS) with the full-size LaserNet of models/, random weights, on a ray-cast synthetic
// HDL-64E sweep, at each precision (--benchmark_filter=bf16 picks one; int8 calibrates the model
// on that sweep first). Per-stage milliseconds are reported as counters, averaged over the
// iterations.
#include <benchmark/benchmark.h>

#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/range_image.h"
#include "random_model.h"
#include "synthetic_sweep.h"

namespace {

// A random model of the configuration, with int8 scales from the benchmark's sweep projected as
// the configuration projects it (they are ignored at fp32 and bf16).
std::string random_model(const std::string& config_name) {
  const std::string path = "/tmp/lasernet_bench_" + config_name + ".lnw";
  std::ifstream in(std::string(LASERNET_MODELS_DIR) + "/" + config_name + ".json");
  std::stringstream text;
  text << in.rdbuf();
  lasernet::bench::write_random_model(text.str(), path, 1);
  const auto sweep = lasernet::detector::testing::synthetic_sweep(4000);
  lasernet::detector::RangeImage image(lasernet::detector::parse_detector_config(text.str(), config_name).projection);
  image.project(sweep.data(), sweep.size());
  lasernet::bench::calibrate_model(path, {image.image()}, 2);
  return path;
}

void Sweep(benchmark::State& state, const std::string& config_name, lasernet::engine::Precision precision) {
  const int threads = static_cast<int>(state.range(0));
  static std::map<std::string, std::string> models;
  if (!models.count(config_name)) models[config_name] = random_model(config_name);
  lasernet::detector::DetectorOptions options;
  options.threads = threads;
  options.precision = precision;
  std::unique_ptr<lasernet::detector::Detector> loaded;
  const lasernet::detector::Status opened = lasernet::detector::Detector::open(models[config_name], options, loaded);
  if (!opened.ok) {
    state.SkipWithError(opened.message.c_str());
    return;
  }
  lasernet::detector::Detector& detector = *loaded;
  const auto sweep = lasernet::detector::testing::synthetic_sweep(4000);
  lasernet::detector::StageTimes sum;
  for (auto _ : state) {
    const auto status = detector.detect(sweep.data(), sweep.size());
    if (!status.ok) state.SkipWithError(status.message.c_str());
    const auto& t = detector.times();
    sum.projection += t.projection, sum.network += t.network, sum.decoding += t.decoding;
    sum.clustering += t.clustering, sum.nms += t.nms;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["projection_ms"] = sum.projection / n;
  state.counters["network_ms"] = sum.network / n;
  state.counters["decoding_ms"] = sum.decoding / n;
  state.counters["clustering_ms"] = sum.clustering / n;
  state.counters["nms_ms"] = sum.nms / n;
  state.counters["detections"] = static_cast<double>(detector.detections().size());
  state.counters["points"] = static_cast<double>(sweep.size());
}

using lasernet::engine::Precision;
BENCHMARK_CAPTURE(Sweep, 64x512 / fp32, std::string("lasernet-64x512"), Precision::kFp32)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK_CAPTURE(Sweep, 64x512 / bf16, std::string("lasernet-64x512"), Precision::kBf16)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK_CAPTURE(Sweep, 64x512 / int8, std::string("lasernet-64x512"), Precision::kInt8)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK_CAPTURE(Sweep, 64x2048 / fp32, std::string("lasernet-64x2048"), Precision::kFp32)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(4.0);
BENCHMARK_CAPTURE(Sweep, 64x2048 / bf16, std::string("lasernet-64x2048"), Precision::kBf16)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(4.0);
BENCHMARK_CAPTURE(Sweep, 64x2048 / int8, std::string("lasernet-64x2048"), Precision::kInt8)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(4.0);

}  // namespace
