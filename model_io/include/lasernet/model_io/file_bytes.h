#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::model_io {

// Upper bounds on what a reader takes in, so a path to /dev/zero, a forged size or a runaway pipe
// ends in an error rather than in gigabytes of memory (docs/limits.md).
inline constexpr std::uint64_t kMaxInputFileBytes = std::uint64_t{4} << 30;  // weights, checkpoints, arrays
inline constexpr std::uint64_t kMaxSweepFileBytes = std::uint64_t{1} << 30;  // one point cloud
inline constexpr std::uint64_t kMaxTextFileBytes = std::uint64_t{64} << 20;  // configurations, labels, calibration
// A pipe, FIFO or character device has no size to check in advance: it is read up to this many bytes.
inline constexpr std::uint64_t kMaxStreamBytes = std::uint64_t{256} << 20;

// The whole file, at most `max_bytes` of it. A regular file is checked by its size before anything
// is read; anything else (a pipe, /dev/stdin) is read up to min(max_bytes, kMaxStreamBytes). A FIFO
// with no writer reads as empty instead of blocking. Throws FormatError naming the path: missing,
// a directory, too large (with the size and the limit), or a failed read.
std::vector<std::uint8_t> read_file_bytes(const std::string& path, std::uint64_t max_bytes = kMaxInputFileBytes);
std::string read_text_file(const std::string& path, std::uint64_t max_bytes = kMaxTextFileBytes);

// Throws ResourceError "SOURCE: out of memory: cannot allocate N bytes (M MiB) PURPOSE", for a reader
// whose allocation failed (std::bad_alloc names neither the file nor the size).
[[noreturn]] void throw_out_of_memory(const std::string& source, std::uint64_t bytes, const std::string& purpose);

}  // namespace lasernet::model_io
