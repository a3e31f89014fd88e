#include "folder_run.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "lasernet/model_io/file_bytes.h"

namespace lasernet::tools {
namespace {

// The largest N a shard may name: more machines than inputs any fleet has, small enough that I/N
// parses without overflow.
constexpr std::uint32_t kMaxShards = 1000000;

std::uint32_t parse_count(const std::string& text, const std::string& whole) {
  if (text.empty() || text.size() > 7 || text.find_first_not_of("0123456789") != std::string::npos)
    throw std::invalid_argument("--shard takes I/N with whole numbers, 0 <= I < N <= " + std::to_string(kMaxShards) +
                                ", found '" + whole + "'");
  return static_cast<std::uint32_t>(std::stoul(text));
}

}  // namespace

Shard parse_shard(const std::string& text) {
  const std::size_t slash = text.find('/');
  if (slash == std::string::npos)
    throw std::invalid_argument("--shard takes I/N (this process's share I of N, from 0), found '" + text + "'");
  Shard shard;
  shard.index = parse_count(text.substr(0, slash), text);
  shard.count = parse_count(text.substr(slash + 1), text);
  if (shard.count < 1 || shard.count > kMaxShards)
    throw std::invalid_argument("--shard " + text + ": N must be 1 to " + std::to_string(kMaxShards));
  if (shard.index >= shard.count)
    throw std::invalid_argument("--shard " + text + ": I must be below N (shards count from 0, as Slurm's and " +
                                "Kubernetes' array indices do)");
  return shard;
}

bool in_shard(const std::string& file_name, const Shard& shard) {
  // 64-bit FNV-1a: fixed by its definition, so every machine and build splits alike.
  std::uint64_t hash = 14695981039346656037ull;
  for (const unsigned char c : file_name) {
    hash ^= c;
    hash *= 1099511628211ull;
  }
  return hash % shard.count == shard.index;
}

bool output_is_complete(const std::string& path, bool json) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
  if (!json) return true;
  try {
    const nlohmann::json parsed = nlohmann::json::parse(model_io::read_text_file(path, model_io::kMaxTextFileBytes));
    return parsed.is_object() && parsed.contains("detections") && parsed["detections"].is_array();
  } catch (const std::exception&) {
    return false;
  }
}

std::string format_duration(double seconds) {
  const long total = std::lround(std::max(0.0, seconds));
  char text[48];
  if (total >= 3600)
    std::snprintf(text, sizeof(text), "%ld h %02ld min", total / 3600, total % 3600 / 60);
  else if (total >= 60)
    std::snprintf(text, sizeof(text), "%ld min %02ld s", total / 60, total % 60);
  else
    std::snprintf(text, sizeof(text), "%ld s", total);
  return text;
}

std::string progress_line(std::size_t done, std::size_t total, std::size_t failed, double elapsed_seconds) {
  std::string line = std::to_string(done) + "/" + std::to_string(total) + " sweeps";
  if (failed > 0) line += " (" + std::to_string(failed) + " failed)";
  if (done == 0 || elapsed_seconds <= 0.0) return line;
  const double rate = static_cast<double>(done) / elapsed_seconds;
  char rate_text[32];
  std::snprintf(rate_text, sizeof(rate_text), ", %.2f sweeps/s", rate);
  line += rate_text;
  if (done < total) line += ", " + format_duration(static_cast<double>(total - done) / rate) + " left";
  return line;
}

}  // namespace lasernet::tools
