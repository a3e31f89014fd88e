#pragma once

#include <cstddef>
#include <string>

namespace lasernet::model_io {

// Writes `size` bytes to `path` so that no reader ever sees part of them: into a temporary file in
// the same folder, flushed and synced, then renamed over `path` (and the folder synced), so `path`
// holds either what it held before or the whole new content, even if the process is killed or the
// disk fills. A failed write removes its temporary file and throws std::runtime_error naming the
// path and the reason. A `path` that names a device or a FIFO (/dev/stdout, /dev/null) is written in
// place, since it cannot be replaced; a symbolic link is followed, so the file it names is replaced
// and the link stays.
void write_file_atomically(const std::string& path, const void* data, std::size_t size);
void write_file_atomically(const std::string& path, const std::string& text);

// Whether a file name is one of write_file_atomically's temporaries (a hidden name ending in
// ".partial"): what a folder's readers skip.
bool is_temporary_file_name(const std::string& file_name);

// Removes the temporaries in `folder` left by writers on this host that no longer run (killed
// mid-write); those of live processes and of other hosts sharing the folder stay. Returns how many
// were removed.
std::size_t remove_stale_temporary_files(const std::string& folder);

}  // namespace lasernet::model_io
