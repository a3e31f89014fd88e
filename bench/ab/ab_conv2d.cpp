// Runs the same convolution layer from two builds of the kernels in one process, alternately, on
// the same buffers, and prints each one's median GFLOPS and the median ratio of their times:
//   lasernet_ab_conv2d A.so B.so channels height width stride_w threads [rounds]
// Each round times three calls of A and three of B, and odd rounds run B first: whichever ran
// second in a pair measured slower on this project's VM (docs/log/performance.md, "Figures moved
// from code comments"). Sharing the buffers keeps the two
// from differing by where their allocations fell in the caches. See tools/scripts/ab-conv2d.sh.
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "random_buffer.h"

namespace {

using lasernet::bench::random_buffer;
using lasernet::kernels::AlignedBuffer;

struct Module {
  std::size_t (*workspace_floats)(int, int, int, int, int) = nullptr;
  int (*run)(int, int, int, int, int, const float*, const float*, const float*, const float*, float*, float*,
             std::size_t) = nullptr;
};

template <typename Fn>
bool bind(void* library, const char* name, Fn& fn) {
  fn = reinterpret_cast<Fn>(dlsym(library, name));
  if (fn == nullptr) std::fprintf(stderr, "lasernet_ab_conv2d: %s\n", dlerror());
  return fn != nullptr;
}

// RTLD_LOCAL keeps each module's copy of the kernels to itself.
bool load(const char* path, Module& m) {
  void* library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (library == nullptr) {
    std::fprintf(stderr, "lasernet_ab_conv2d: %s\n", dlerror());
    return false;
  }
  return bind(library, "lasernet_ab_conv2d_workspace_floats", m.workspace_floats) &&
         bind(library, "lasernet_ab_conv2d_run", m.run);
}

bool parse_positive(const char* text, int& value) {
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || v < 1 || v > 1 << 20) return false;
  value = static_cast<int>(v);
  return true;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

int main(int argc, char** argv) {
  int shape[5] = {0, 0, 0, 0, 0}, rounds = 40;
  bool ok = argc == 8 || argc == 9;
  for (int i = 0; ok && i < 5; ++i) ok = parse_positive(argv[3 + i], shape[i]);
  if (ok && argc == 9) ok = parse_positive(argv[8], rounds);
  if (!ok) {
    std::fprintf(stderr, "usage: %s A.so B.so channels height width stride_w threads [rounds]\n", argv[0]);
    return 2;
  }
  const int channels = shape[0], height = shape[1], width = shape[2], stride_w = shape[3], threads = shape[4];
  Module modules[2];
  std::size_t workspace_floats = 0;
  for (int i = 0; i < 2; ++i) {
    if (!load(argv[1 + i], modules[i])) return 1;
    const std::size_t needed = modules[i].workspace_floats(channels, height, width, stride_w, threads);
    if (needed == 0) {
      std::fprintf(stderr, "lasernet_ab_conv2d: %s rejects this layer\n", argv[1 + i]);
      return 1;
    }
    workspace_floats = std::max(workspace_floats, needed);
  }
  const std::size_t c = static_cast<std::size_t>(channels);
  const std::size_t pixels_in = static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  const std::size_t out_w = static_cast<std::size_t>((width - 1) / stride_w + 1);
  const std::size_t pixels_out = static_cast<std::size_t>(height) * out_w;
  const AlignedBuffer input = random_buffer(c * pixels_in, 1), weight = random_buffer(c * c * 9, 2);
  const AlignedBuffer bias = random_buffer(c, 3);
  const AlignedBuffer residual = random_buffer(c * pixels_out, 4);
  AlignedBuffer output(c * pixels_out), workspace(workspace_floats);
  const auto run = [&](const Module& m) {
    return m.run(channels, height, width, stride_w, threads, input.data(), weight.data(), bias.data(), residual.data(),
                 output.data(), workspace.data(), workspace.size());
  };
  for (int i = 0; i < 2; ++i) {
    if (run(modules[i]) != 0) {
      std::fprintf(stderr, "lasernet_ab_conv2d: %s cannot run this layer\n", argv[1 + i]);
      return 1;
    }
  }
  const double flops = 2.0 * static_cast<double>(c * c * 9 * pixels_out);
  constexpr int kCallsPerSample = 3;
  std::vector<double> gflops[2], ratio;
  for (int round = 0; round < rounds; ++round) {
    double seconds[2] = {0.0, 0.0};
    for (int turn = 0; turn < 2; ++turn) {
      const int i = round % 2 == 0 ? turn : 1 - turn;
      const auto start = std::chrono::steady_clock::now();
      for (int call = 0; call < kCallsPerSample; ++call) run(modules[i]);
      seconds[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / kCallsPerSample;
      gflops[i].push_back(flops / seconds[i] * 1e-9);
    }
    ratio.push_back(seconds[0] / seconds[1]);
  }
  std::printf(
      "conv 3x3 %d ch, %dx%d, stride (1,%d), %d threads, %d rounds: A %.1f GFLOPS, B %.1f GFLOPS, "
      "B is %.3fx as fast as A (10-90%%: %.3f-%.3f)\n",
      channels, height, width, stride_w, threads, rounds, quantile(gflops[0], 0.5), quantile(gflops[1], 0.5),
      quantile(ratio, 0.5), quantile(ratio, 0.1), quantile(ratio, 0.9));
  return 0;
}
