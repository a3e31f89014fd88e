#pragma once

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "lasernet/engine/calibration.h"
#include "lasernet/engine/network.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::bench {

// Writes a weight file for `config_json` with He-scaled random convolution weights, small random
// biases and batch norms at identity statistics, so activations stay in a realistic range however
// deep the network is. Benchmarks need weights that exercise every layer, not trained ones.
inline void write_random_model(const std::string& config_json, const std::string& path, unsigned seed) {
  const auto params =
      model_io::expected_parameters(model_io::graph_spec(model_io::parse_model_config(config_json, path)));
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<std::vector<float>> storage;
  std::vector<model_io::TensorToWrite> tensors;
  storage.reserve(params.size());
  auto ends_with = [](const std::string& s, const char* suffix) {
    const std::string t(suffix);
    return s.size() >= t.size() && s.compare(s.size() - t.size(), t.size(), t) == 0;
  };
  for (const auto& p : params) {
    std::int64_t n = 1;
    for (std::int64_t d : p.shape) n *= d;
    storage.emplace_back(static_cast<std::size_t>(n));
    const bool unit = ends_with(p.name, "running_var") ||
                      (p.shape.size() == 1 && p.name.find("bn") != std::string::npos && ends_with(p.name, ".weight"));
    const float scale = p.shape.size() == 4 ? 1.0f / std::sqrt(static_cast<float>(n / p.shape[0])) : 0.1f;
    for (float& v : storage.back()) v = unit ? 1.0f : scale * normal(rng);
    tensors.push_back({p.name, p.shape, storage.back().data()});
  }
  model_io::write_weight_file(path, config_json, tensors);
}

// Rewrites the weight file at `path` with int8 activation scales calibrated (lasernet-quantize's
// defaults) on `inputs`, range images of the model's input size: what an int8 benchmark of a
// random-weight model loads. The speed does not depend on where the scales come from, only that
// they are of the scale the values have.
inline void calibrate_model(const std::string& path, const std::vector<const float*>& inputs, int threads) {
  const model_io::WeightFile weights = model_io::WeightFile::open(path);
  engine::Network network = engine::Network::from_weights(weights);
  network.prepare(weights.config().input_height, weights.config().input_width, threads);
  engine::Calibration calibration(network);
  for (const float* input : inputs) calibration.observe(input, threads);
  // The file is replaced through a rename, so the mapping the tensors point into stays valid.
  model_io::write_weight_file(path, weights.config().json, model_io::tensors_to_write(weights), calibration.scales({}));
}

}  // namespace lasernet::bench
