#include "lasernet/model_io/file_bytes.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <new>

#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {
namespace {

class Descriptor {
 public:
  explicit Descriptor(int fd) : fd_(fd) {}
  ~Descriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  Descriptor(const Descriptor&) = delete;
  Descriptor& operator=(const Descriptor&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

std::string mib(std::uint64_t bytes) { return std::to_string(bytes >> 20) + " MiB"; }

}  // namespace

void throw_out_of_memory(const std::string& source, std::uint64_t bytes, const std::string& purpose) {
  throw ResourceError(source + ": out of memory: cannot allocate " + std::to_string(bytes) + " bytes (" + mib(bytes) +
                      ") " + purpose);
}

std::vector<std::uint8_t> read_file_bytes(const std::string& path, std::uint64_t max_bytes) {
  // O_NONBLOCK only for the open: a FIFO without a writer would otherwise block it forever.
  const Descriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK));
  if (fd.get() < 0) throw FormatError(path + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) throw FormatError(path + ": cannot stat: " + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw FormatError(path + ": is a directory, not a file");
  const int flags = ::fcntl(fd.get(), F_GETFL);
  if (flags < 0 || ::fcntl(fd.get(), F_SETFL, flags & ~O_NONBLOCK) != 0)
    throw FormatError(path + ": cannot read: " + std::strerror(errno));

  const bool regular = S_ISREG(st.st_mode);
  const std::uint64_t limit = regular ? max_bytes : std::min(max_bytes, kMaxStreamBytes);
  if (regular && static_cast<std::uint64_t>(st.st_size) > limit)
    throw FormatError(path + ": is " + std::to_string(st.st_size) + " bytes, more than the " + mib(limit) +
                      " this kind of file may have");
  std::vector<std::uint8_t> bytes;
  try {
    if (regular) bytes.reserve(static_cast<std::size_t>(st.st_size));
  } catch (const std::bad_alloc&) {
    throw_out_of_memory(path, static_cast<std::uint64_t>(st.st_size), "to read it");
  }
  std::uint8_t chunk[1 << 16];
  while (true) {
    const ssize_t got = ::read(fd.get(), chunk, sizeof(chunk));
    if (got < 0) {
      if (errno == EINTR) continue;
      throw FormatError(path + ": read failed: " + std::strerror(errno));
    }
    if (got == 0) break;
    if (static_cast<std::uint64_t>(got) > limit - bytes.size())
      throw FormatError(path + (regular ? ": grew past " : ": is not a regular file and gives more than ") +
                        mib(limit) + (regular ? " while being read" : ", the most read from a pipe or device"));
    try {
      bytes.insert(bytes.end(), chunk, chunk + got);
    } catch (const std::bad_alloc&) {
      throw_out_of_memory(path, bytes.size() + static_cast<std::uint64_t>(got), "to read it");
    }
  }
  return bytes;
}

std::string read_text_file(const std::string& path, std::uint64_t max_bytes) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path, max_bytes);
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace lasernet::model_io
