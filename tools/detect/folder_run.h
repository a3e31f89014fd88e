#pragma once

// The parts of a long folder run (a fleet's logs) that do not depend on the detector: which share of
// the inputs a shard takes, whether an earlier run's output is complete, and the progress line.

#include <cstddef>
#include <cstdint>
#include <string>

namespace lasernet::tools {

// --shard I/N: this process takes the inputs whose file name hashes to I modulo N.
struct Shard {
  std::uint32_t index = 0, count = 1;
};

// Parses "I/N" (0 <= I < N); throws std::invalid_argument naming the problem.
Shard parse_shard(const std::string& text);

// Whether the input named `file_name` belongs to `shard`. A hash of the name, not a position in the
// listing, so that each input's shard stays the same when the folder gains or loses files between
// the launch of one shard and another's: no input is done twice or never.
bool in_shard(const std::string& file_name, const Shard& shard);

// Whether `path` holds a finished output of lasernet-detect: a regular file, and for JSON one that
// parses as the detector's object. Outputs are written atomically, so a present file is a complete
// one; the parse also refuses files written by other means (an older version, a copy cut short).
bool output_is_complete(const std::string& path, bool json);

// "1 h 02 min", "3 min 05 s", "42 s".
std::string format_duration(double seconds);

// The running line: done/total, failures, the rate, the time left at that rate.
std::string progress_line(std::size_t done, std::size_t total, std::size_t failed, double elapsed_seconds);

}  // namespace lasernet::tools
