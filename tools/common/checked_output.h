#pragma once

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "lasernet/model_io/atomic_file.h"

namespace lasernet::tools {

// Every tool's last step: flushes standard output and returns the exit status, 1 with a message
// when anything printed was lost (a full disk, /dev/full, a closed pipe), since a caller that reads
// a truncated detection list would otherwise take it for the whole one.
inline int finish_stdout(const char* tool) {
  if (std::fflush(stdout) == 0 && !std::ferror(stdout)) return 0;
  std::fprintf(stderr, "%s: error: writing standard output failed: %s\n", tool, std::strerror(errno));
  return 1;
}

// Writes `text` to `path` whole or not at all (a reader never sees a partial file), or throws
// naming the path.
inline void write_text_file(const std::string& path, const std::string& text) {
  model_io::write_file_atomically(path, text);
}

}  // namespace lasernet::tools
