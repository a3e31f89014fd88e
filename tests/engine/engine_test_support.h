#pragma once

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "lasernet/engine/network.h"
#include "lasernet/model_io/model_config.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::engine::testing {

// Every LaserNet module present, narrow, with an odd-sized up-sampling kernel option.
inline std::string small_config_json(const std::string& stride = "[1, 2]", const std::string& kernel = "[1, 4]") {
  return R"({"input": {"channels": 5, "height": 16, "width": 64},
    "modules": {"1a": {"width": 8, "blocks": 2}, "2a": {"width": 8, "blocks": 2}, "3a": {"width": 16, "blocks": 1},
                "1b": {"width": 8, "blocks": 1}, "2b": {"width": 16, "blocks": 1}, "1c": {"width": 16, "blocks": 2}},
    "downsample_stride": )" +
         stride + R"(, "upsample_kernel": )" + kernel + R"(,
    "head": {"classes": ["vehicle", "bike", "pedestrian"], "components": [3, 1, 1]}})";
}

// A detector-sized network for the tests that run whole sweeps: one residual block per module,
// `narrow` channels in 1a, 2a and 1b and `wide` in 3a, 2b and 1c, over a height x width image;
// `extra` adds top-level fields such as "projection" or "postprocess".
inline std::string one_block_config_json(int height, int width, int narrow, int wide, const std::string& extra) {
  const std::string n = std::to_string(narrow), w = std::to_string(wide);
  const auto module = [](const std::string& name, const std::string& channels) {
    return "\"" + name + "\": {\"width\": " + channels + ", \"blocks\": 1}";
  };
  return R"({"input": {"channels": 5, "height": )" + std::to_string(height) + R"(, "width": )" + std::to_string(width) +
         R"(},
    "modules": {)" +
         module("1a", n) + ", " + module("2a", n) + ", " + module("3a", w) + ", " + module("1b", n) + ", " +
         module("2b", w) + ", " + module("1c", w) + R"(},
    "downsample_stride": [1, 2], "upsample_kernel": [1, 4],
    "head": {"classes": ["vehicle", "bike", "pedestrian"], "components": [3, 1, 1]}, )" +
         extra + "}";
}

// A weight file with He-scaled random weights and batch-norm statistics far from identity, so
// folding errors show.
inline model_io::WeightFile random_weights(const std::string& config_json, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> uniform(0.5f, 1.5f);
  const auto params =
      model_io::expected_parameters(model_io::graph_spec(model_io::parse_model_config(config_json, "test config")));
  std::vector<std::vector<float>> storage;
  std::vector<model_io::TensorToWrite> tensors;
  storage.reserve(params.size());
  auto ends_with = [](const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  for (const model_io::ParameterSpec& p : params) {
    std::int64_t n = 1;
    for (std::int64_t d : p.shape) n *= d;
    storage.emplace_back(static_cast<std::size_t>(n));
    const bool weight = p.shape.size() == 4;
    const float fan_in = weight ? static_cast<float>(n / p.shape[0]) : 1.0f;
    for (float& v : storage.back()) {
      if (ends_with(p.name, "running_var") || (!weight && ends_with(p.name, "bn1.weight")))
        v = uniform(rng);
      else if (weight)
        v = normal(rng) / std::sqrt(fan_in);
      else
        v = 0.3f * normal(rng);
    }
    tensors.push_back({p.name, p.shape, storage.back().data()});
  }
  const std::vector<std::uint8_t> bytes = model_io::serialize_weight_file(config_json, tensors);
  return model_io::WeightFile::from_bytes(bytes.data(), bytes.size(), "random weights");
}

inline std::vector<float> random_input(std::size_t count, unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> v(count);
  for (float& x : v) x = normal(rng);
  return v;
}

// One run of a prepared network on `input`: its output.
inline std::vector<float> run_once(Network& net, const std::vector<float>& input, int threads) {
  std::vector<float> out(static_cast<std::size_t>(net.output_channels() * net.height() * net.width()));
  net.run(input.data(), out.data(), threads);
  return out;
}

// ||got - expected|| / ||expected||, in double.
inline double relative_rms(const std::vector<float>& got, const std::vector<float>& expected) {
  double diff = 0, norm = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    diff += (static_cast<double>(got[i]) - expected[i]) * (static_cast<double>(got[i]) - expected[i]);
    norm += static_cast<double>(expected[i]) * expected[i];
  }
  return std::sqrt(diff / norm);
}

}  // namespace lasernet::engine::testing
