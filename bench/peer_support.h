#pragma once
// What the two oneDNN peer programs share: the clock, the --threads list, and a random-weight model
// of a configuration written where the engine can load it.

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "random_model.h"

namespace lasernet::bench {

inline double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// "1,2" -> {1, 2}; throws std::invalid_argument naming an item that is not a positive integer.
inline std::vector<int> parse_thread_list(const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    std::size_t end = 0;
    int threads = 0;
    try {
      threads = std::stoi(item, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (end != item.size() || threads < 1)
      throw std::invalid_argument("--threads: '" + item + "' is not a positive integer");
    out.push_back(threads);
  }
  if (out.empty()) throw std::invalid_argument("--threads: the list is empty");
  return out;
}

// Writes a random-weight model of `config_json` to the temporary directory and returns its path;
// the caller removes it once loaded.
inline std::string write_temporary_random_model(const std::string& config_json, const std::string& tag) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("lasernet-" + tag + "-" + std::to_string(::getpid()) + ".lnw"))
          .string();
  write_random_model(config_json, path, 7);
  return path;
}

}  // namespace lasernet::bench
