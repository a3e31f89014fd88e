// Test helper for tests/parity/decode_parity_test.py: decodes every component of every pixel of a
// head tensor with the detector's own functions.
//   decode_dump config.json head.npy xy.npy probabilities.npy decoded.npy
// head [head_channels, N], xy [N, 2]; writes [N, classes + 1] and [N, components, 7] as in
// tools/reference/lasernet_model.py decode().
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <vector>

#include "lasernet/detector/detector_config.h"
#include "lasernet/detector/head_decoder.h"
#include "lasernet/model_io/npy.h"

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: decode_dump config.json head.npy xy.npy probabilities.npy decoded.npy\n");
    return 2;
  }
  try {
    std::ifstream in(argv[1]);
    std::stringstream text;
    text << in.rdbuf();
    const auto config = lasernet::detector::parse_detector_config(text.str(), argv[1]);
    const lasernet::detector::HeadLayout layout(config.components);
    const auto head = lasernet::model_io::read_npy(argv[2]);
    const auto xy = lasernet::model_io::read_npy(argv[3]);
    const std::int64_t n = xy.shape.at(0), classes = layout.classes();
    std::int64_t total = 0;
    for (std::int64_t c = 0; c < classes; ++c) total += layout.components(c);
    std::vector<float> probabilities(static_cast<std::size_t>(n * (classes + 1)));
    std::vector<float> decoded(static_cast<std::size_t>(n * total * 7));
    std::vector<float> weights(64);
    for (std::int64_t i = 0; i < n; ++i) {
      lasernet::detector::class_probabilities(layout, head.data.data(), n, i,
                                              &probabilities[static_cast<std::size_t>(i * (classes + 1))]);
      std::int64_t slot = 0;
      for (std::int64_t c = 0; c < classes; ++c) {
        lasernet::detector::mixture_weights(layout, head.data.data(), n, i, c, weights.data());
        for (std::int64_t k = 0; k < layout.components(c); ++k, ++slot) {
          float values[8];
          for (int v = 0; v < 8; ++v)
            values[v] = head.data[static_cast<std::size_t>((layout.component(c, k) + v) * n + i)];
          const auto d = lasernet::detector::decode_component(xy.data[2 * i], xy.data[2 * i + 1], values);
          float* out = &decoded[static_cast<std::size_t>((i * total + slot) * 7)];
          out[0] = d.box.center_x, out[1] = d.box.center_y, out[2] = d.box.heading;
          out[3] = d.box.length, out[4] = d.box.width, out[5] = d.sigma;
          out[6] = weights[static_cast<std::size_t>(k)];
        }
      }
    }
    lasernet::model_io::write_npy(argv[4], {n, classes + 1}, probabilities.data());
    lasernet::model_io::write_npy(argv[5], {n, total, 7}, decoded.data());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "decode_dump: %s\n", e.what());
    return 1;
  }
  return 0;
}
