// Runs the same convolution layer from two builds of the kernels in one process, alternately, and
// prints each one's median GFLOPS and the median ratio of their times. Usage:
//   lasernet_ab_conv2d A.so B.so channels height width stride_w threads [rounds]
// Each round times three calls of A and three of B; odd rounds run B first, since whichever runs
// second after the other measured 2-5% slower on this project's VM. See tools/scripts/ab-conv2d.sh.
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

struct Module {
  void* (*create)(int, int, int, int, int) = nullptr;
  double (*flops)(const void*) = nullptr;
  int (*run)(void*) = nullptr;
  void (*destroy)(void*) = nullptr;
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
  return bind(library, "lasernet_ab_layer_create", m.create) && bind(library, "lasernet_ab_layer_flops", m.flops) &&
         bind(library, "lasernet_ab_layer_run", m.run) && bind(library, "lasernet_ab_layer_destroy", m.destroy);
}

bool parse_positive(const char* text, int& value) {
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || v < 1 || v > 1 << 20) return false;
  value = static_cast<int>(v);
  return true;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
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
  Module modules[2];
  void* layers[2] = {nullptr, nullptr};
  for (int i = 0; i < 2; ++i) {
    if (!load(argv[1 + i], modules[i])) return 1;
    layers[i] = modules[i].create(shape[0], shape[1], shape[2], shape[3], shape[4]);
    if (layers[i] == nullptr || modules[i].run(layers[i]) != 0) {
      std::fprintf(stderr, "lasernet_ab_conv2d: %s cannot run this layer\n", argv[1 + i]);
      return 1;
    }
  }
  constexpr int kCallsPerSample = 3;
  std::vector<double> gflops[2], ratio;
  for (int round = 0; round < rounds; ++round) {
    double seconds[2] = {0.0, 0.0};
    for (int turn = 0; turn < 2; ++turn) {
      const int i = round % 2 == 0 ? turn : 1 - turn;
      const auto start = std::chrono::steady_clock::now();
      for (int c = 0; c < kCallsPerSample; ++c) modules[i].run(layers[i]);
      seconds[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / kCallsPerSample;
      gflops[i].push_back(modules[i].flops(layers[i]) / seconds[i] * 1e-9);
    }
    ratio.push_back(seconds[0] / seconds[1]);
  }
  std::printf("conv 3x3 %d ch, %dx%d, stride (1,%d), %d threads, %d rounds: A %.1f GFLOPS, B %.1f GFLOPS, "
              "B is %.3fx as fast as A (10-90%%: %.3f-%.3f)\n",
              shape[0], shape[1], shape[2], shape[3], shape[4], rounds, median(gflops[0]), median(gflops[1]),
              median(ratio), quantile(ratio, 0.1), quantile(ratio, 0.9));
  for (int i = 0; i < 2; ++i) modules[i].destroy(layers[i]);
  return 0;
}
