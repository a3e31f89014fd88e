#pragma once
// What the benchmark programs without a Google Benchmark harness share: the clock, a timed
// stretch of calls and the positive-integer lists of their flags (--threads 1,2, --channels 16,24).

#include <chrono>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace lasernet::bench {

inline double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Seconds per call over a stretch of `budget` seconds (at least 2 calls, after one warm-up call).
template <typename F>
double time_calls(F&& f, double budget) {
  f();
  int calls = 0;
  const double start = now_seconds();
  double elapsed = 0.0;
  while (calls < 2 || elapsed < budget) {
    f();
    ++calls;
    elapsed = now_seconds() - start;
  }
  return elapsed / calls;
}

// "1,2" -> {1, 2}; throws std::invalid_argument naming `flag` and an item that is not a positive
// integer.
inline std::vector<int> parse_positive_list(const std::string& flag, const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    std::size_t end = 0;
    int value = 0;
    try {
      value = std::stoi(item, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != item.size() || value < 1)
      throw std::invalid_argument(flag + ": '" + item + "' is not a positive integer");
    out.push_back(value);
  }
  if (out.empty()) throw std::invalid_argument(flag + ": the list is empty");
  return out;
}

inline std::vector<int> parse_thread_list(const std::string& text) { return parse_positive_list("--threads", text); }

}  // namespace lasernet::bench
