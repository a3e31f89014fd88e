#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "lasernet/model_io/model_config.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::model_io::testing {

// A LaserNet with every module present but tiny, so files are a few kilobytes.
inline std::string tiny_config_json() {
  return R"({"format": "lasernet-config", "version": 1,
    "input": {"channels": 5, "height": 8, "width": 16},
    "modules": {"1a": {"width": 4, "blocks": 1}, "2a": {"width": 4, "blocks": 2}, "3a": {"width": 8, "blocks": 1},
                "1b": {"width": 4, "blocks": 1}, "2b": {"width": 8, "blocks": 1}, "1c": {"width": 8, "blocks": 1}},
    "downsample_stride": [1, 2], "upsample_kernel": [1, 4], "batch_norm_eps": 1e-5,
    "head": {"classes": ["vehicle", "bike", "pedestrian"], "components": [3, 1, 1]}})";
}

// Random values for every parameter the configuration implies, kept alive with the views into them.
struct RandomParameters {
  std::vector<std::vector<float>> storage;
  std::vector<TensorToWrite> tensors;

  explicit RandomParameters(const std::string& config_json, unsigned seed = 1) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
    const auto params = expected_parameters(graph_spec(parse_model_config(config_json, "test config")));
    storage.reserve(params.size());
    for (const ParameterSpec& p : params) {
      std::int64_t n = 1;
      for (std::int64_t d : p.shape) n *= d;
      storage.emplace_back(static_cast<std::size_t>(n));
      for (float& v : storage.back()) v = dist(rng);
      tensors.push_back({p.name, p.shape, storage.back().data()});
    }
  }
};

}  // namespace lasernet::model_io::testing
