#include "lasernet/model_io/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace lasernet::model_io {
namespace {

constexpr const char* kTemporarySuffix = ".partial";
// More links than this in a row is a loop, as the kernel's own limit (MAXSYMLINKS) says.
constexpr int kMaxLinksFollowed = 40;

[[noreturn]] void fail(const std::string& path, const std::string& what, int error) {
  throw std::runtime_error(path + ": " + what + ": " + std::strerror(error));
}

// This host's name as one dot-free token, so a temporary's name splits unambiguously from the right.
std::string host_token() {
  char name[256] = {};
  if (::gethostname(name, sizeof(name) - 1) != 0 || name[0] == '\0') return "host";
  std::string token(name);
  for (char& c : token)
    if (c == '.' || c == '/') c = '_';
  return token;
}

// The file a chain of symbolic links ends at (the path itself when it is no link).
std::string resolve_links(const std::string& path) {
  std::filesystem::path current(path);
  for (int hop = 0; hop < kMaxLinksFollowed; ++hop) {
    struct stat st {};
    if (::lstat(current.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return current.string();
    std::error_code ec;
    const std::filesystem::path target = std::filesystem::read_symlink(current, ec);
    if (ec) fail(path, "cannot read the symbolic link " + current.string(), ec.value());
    current = target.is_absolute() ? target : current.parent_path() / target;
  }
  fail(path, "cannot follow its symbolic links", ELOOP);
}

// 0, or the errno of the write that failed.
int write_all(int fd, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  while (size > 0) {
    const ssize_t written = ::write(fd, bytes, size);
    if (written < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    bytes += written;
    size -= static_cast<std::size_t>(written);
  }
  return 0;
}

// Devices and FIFOs: there is nothing to rename over, so the bytes go to the file itself.
void write_in_place(const std::string& path, const void* data, std::size_t size) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
  if (fd < 0) fail(path, "cannot open for writing", errno);
  const int error = write_all(fd, data, size);
  if (error != 0) {
    ::close(fd);
    fail(path, "write failed", error);
  }
  if (::close(fd) != 0) fail(path, "write failed", errno);
}

void sync_folder(const std::string& folder) {
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;  // the rename already happened; only its durability across a power loss is at stake
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

void write_file_atomically(const std::string& requested_path, const void* data, std::size_t size) {
  const std::string path = resolve_links(requested_path);
  struct stat existing {};
  const bool exists = ::stat(path.c_str(), &existing) == 0;
  if (exists && S_ISDIR(existing.st_mode)) fail(requested_path, "cannot write", EISDIR);
  if (exists && !S_ISREG(existing.st_mode)) return write_in_place(path, data, size);

  static std::atomic<unsigned long> serial{0};
  const std::filesystem::path target(path);
  const std::string folder = target.has_parent_path() ? target.parent_path().string() : ".";
  const std::string temporary = (target.has_parent_path() ? folder + "/" : std::string()) + "." +
                                target.filename().string() + "." + host_token() + "." + std::to_string(::getpid()) +
                                "." + std::to_string(serial++) + kTemporarySuffix;
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) fail(requested_path, "cannot create " + temporary, errno);
  std::string step = "write failed";
  int error = write_all(fd, data, size);
  if (error == 0 && exists && ::fchmod(fd, existing.st_mode & 07777) != 0) error = errno, step = "cannot keep its mode";
  if (error == 0 && ::fsync(fd) != 0 && errno != EINVAL) error = errno, step = "sync failed";
  if (::close(fd) != 0 && error == 0) error = errno, step = "write failed";
  if (error == 0 && ::rename(temporary.c_str(), path.c_str()) != 0)
    error = errno, step = "cannot rename " + temporary + " to it";
  if (error != 0) {
    ::unlink(temporary.c_str());
    fail(requested_path, step, error);
  }
  sync_folder(folder);
}

void write_file_atomically(const std::string& path, const std::string& text) {
  write_file_atomically(path, text.data(), text.size());
}

bool is_temporary_file_name(const std::string& file_name) {
  const std::size_t suffix = std::strlen(kTemporarySuffix);
  return file_name.size() > suffix + 1 && file_name[0] == '.' &&
         file_name.compare(file_name.size() - suffix, suffix, kTemporarySuffix) == 0;
}

std::size_t remove_stale_temporary_files(const std::string& folder) {
  const std::string host = host_token();
  std::size_t removed = 0;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (!is_temporary_file_name(name)) continue;
    // .NAME.HOST.PID.SERIAL.partial, split from the right.
    const std::string stem = name.substr(0, name.size() - std::strlen(kTemporarySuffix));
    const std::size_t serial_dot = stem.rfind('.');
    if (serial_dot == std::string::npos || serial_dot == 0) continue;
    const std::size_t pid_dot = stem.rfind('.', serial_dot - 1);
    if (pid_dot == std::string::npos || pid_dot == 0) continue;
    const std::size_t host_dot = stem.rfind('.', pid_dot - 1);
    if (host_dot == std::string::npos) continue;
    if (stem.compare(host_dot + 1, pid_dot - host_dot - 1, host) != 0) continue;
    const std::string pid_text = stem.substr(pid_dot + 1, serial_dot - pid_dot - 1);
    if (pid_text.empty() || pid_text.find_first_not_of("0123456789") != std::string::npos || pid_text.size() > 9)
      continue;
    const pid_t pid = static_cast<pid_t>(std::stol(pid_text));
    if (pid == ::getpid() || ::kill(pid, 0) == 0 || errno != ESRCH) continue;
    if (::unlink(entry.path().c_str()) == 0) ++removed;
  }
  return removed;
}

}  // namespace lasernet::model_io
