// Embedding the engine: load a .lnw model once, plan for the sweep size, then run sweep after
// sweep with no allocation. Build: link liblasernet.a and OpenMP.
//   example_run_network model.lnw [width]
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <vector>

#include "lasernet/engine/network.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s model.lnw [width]\n", argv[0]);
    return 2;
  }
  try {
    lasernet::engine::Network network = lasernet::engine::Network::load(argv[1]);
    const std::int64_t height = network.config().input_height;
    const std::int64_t width = argc > 2 ? std::atoll(argv[2]) : network.config().input_width;
    const int threads = 2;
    network.prepare(height, width, threads);

    std::vector<float> range_image(static_cast<std::size_t>(network.input_channels() * height * width), 0.0f);
    std::vector<float> head(static_cast<std::size_t>(network.output_channels() * height * width));
    for (int sweep = 0; sweep < 3; ++sweep) network.run(range_image.data(), head.data(), threads);

    const lasernet::engine::MemoryReport memory = network.memory();
    std::printf("%lld head channels per pixel; activation arena %.1f MiB instead of %.1f MiB\n",
                static_cast<long long>(network.output_channels()), memory.arena_bytes / 1048576.0,
                memory.sum_intermediate_bytes / 1048576.0);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
