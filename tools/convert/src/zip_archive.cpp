#include "lasernet/convert/zip_archive.h"

#include <cstring>

#include "lasernet/model_io/crc32.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;

constexpr std::uint32_t kEndOfCentralDirectory = 0x06054b50u;
constexpr std::uint32_t kZip64Locator = 0x07064b50u;
constexpr std::uint32_t kZip64EndOfCentralDirectory = 0x06064b50u;
constexpr std::uint32_t kCentralDirectoryEntry = 0x02014b50u;
constexpr std::uint32_t kLocalHeader = 0x04034b50u;
constexpr std::uint16_t kZip64ExtraField = 0x0001;

class Cursor {
 public:
  Cursor(const std::uint8_t* bytes, std::size_t size, const std::string& source)
      : bytes_(bytes), size_(size), source_(source) {}

  template <typename T>
  T read(std::uint64_t at, const char* what) const {
    if (at > size_ || sizeof(T) > size_ - at)
      throw FormatError(source_ + ": zip " + what + " at offset " + std::to_string(at) +
                        " runs past the end of the file (truncated?)");
    T v;
    std::memcpy(&v, bytes_ + at, sizeof(T));
    return v;
  }

  void require(std::uint64_t at, std::uint64_t length, const std::string& what) const {
    if (at > size_ || length > size_ - at)
      throw FormatError(source_ + ": zip " + what + " [" + std::to_string(at) + ", +" + std::to_string(length) +
                        ") runs past the end of the file at " + std::to_string(size_) + " (truncated?)");
  }

 private:
  const std::uint8_t* bytes_;
  std::size_t size_;
  const std::string& source_;
};

struct Directory {
  std::uint64_t count = 0, size = 0, offset = 0;
};

// The end-of-central-directory record (22 bytes plus a comment of at most 65535, so searched
// backwards), and its zip64 twin where a field is saturated.
Directory find_directory(const Cursor& c, std::size_t size, const std::string& source) {
  if (size < 22) throw FormatError(source + ": too short to be a zip archive (" + std::to_string(size) + " bytes)");
  std::uint64_t eocd = size - 22;
  const std::uint64_t lowest = size > 22 + 65535 ? size - 22 - 65535 : 0;
  while (c.read<std::uint32_t>(eocd, "end record") != kEndOfCentralDirectory) {
    if (eocd == lowest)
      throw FormatError(source + ": no zip end-of-central-directory record (not a zip, or truncated)");
    --eocd;
  }
  if (c.read<std::uint16_t>(eocd + 4, "end record") != 0 || c.read<std::uint16_t>(eocd + 6, "end record") != 0)
    throw FormatError(source + ": multi-disk zip archives are not supported");
  Directory d{c.read<std::uint16_t>(eocd + 10, "end record"), c.read<std::uint32_t>(eocd + 12, "end record"),
              c.read<std::uint32_t>(eocd + 16, "end record")};
  if (d.count == 0xFFFF || d.size == 0xFFFFFFFFu || d.offset == 0xFFFFFFFFu) {
    if (eocd < 20 || c.read<std::uint32_t>(eocd - 20, "zip64 locator") != kZip64Locator)
      throw FormatError(source + ": zip end record needs zip64 but the zip64 locator is missing");
    const auto zip64 = c.read<std::uint64_t>(eocd - 20 + 8, "zip64 locator");
    if (c.read<std::uint32_t>(zip64, "zip64 end record") != kZip64EndOfCentralDirectory)
      throw FormatError(source + ": zip64 end record signature is wrong at offset " + std::to_string(zip64));
    d = {c.read<std::uint64_t>(zip64 + 32, "zip64 end record"), c.read<std::uint64_t>(zip64 + 40, "zip64 end record"),
         c.read<std::uint64_t>(zip64 + 48, "zip64 end record")};
  }
  c.require(d.offset, d.size, "central directory");
  // Each central entry takes at least 46 bytes, which bounds a forged count.
  if (d.count > d.size / 46)
    throw FormatError(source + ": zip central directory claims " + std::to_string(d.count) + " entries in " +
                      std::to_string(d.size) + " bytes");
  return d;
}

// The zip64 extra field holds 64-bit values for exactly the fields saturated at 0xFFFFFFFF, in order.
void read_zip64_extra(const Cursor& c, std::uint64_t extra, std::uint64_t extra_end, const std::string& name,
                      const std::string& source, std::uint64_t& uncompressed, std::uint64_t& compressed,
                      std::uint64_t& local) {
  while (extra + 4 <= extra_end) {
    const auto id = c.read<std::uint16_t>(extra, "extra field");
    const auto length = c.read<std::uint16_t>(extra + 2, "extra field");
    if (id == kZip64ExtraField) {
      std::uint64_t p = extra + 4;
      const std::uint64_t end = p + length;
      for (std::uint64_t* field : {&uncompressed, &compressed, &local}) {
        if (*field != 0xFFFFFFFFu) continue;
        if (p + 8 > end) throw FormatError(source + ": zip entry '" + name + "' has a short zip64 field");
        *field = c.read<std::uint64_t>(p, "zip64 field");
        p += 8;
      }
    }
    extra += 4 + length;
  }
}

// Central directory entry `index` at `at`, checked against its local header; `at` moves past it.
ZipArchive::Entry read_entry(const Cursor& c, const std::uint8_t* bytes, std::uint64_t& at, std::uint64_t index,
                             const std::string& source) {
  if (c.read<std::uint32_t>(at, "central directory entry") != kCentralDirectoryEntry)
    throw FormatError(source + ": zip central directory entry " + std::to_string(index) + " at offset " +
                      std::to_string(at) + " has a wrong signature");
  ZipArchive::Entry e;
  const auto flags = c.read<std::uint16_t>(at + 8, "central directory entry");
  e.method = c.read<std::uint16_t>(at + 10, "central directory entry");
  e.crc = c.read<std::uint32_t>(at + 16, "central directory entry");
  std::uint64_t compressed = c.read<std::uint32_t>(at + 20, "central directory entry");
  std::uint64_t uncompressed = c.read<std::uint32_t>(at + 24, "central directory entry");
  const auto name_length = c.read<std::uint16_t>(at + 28, "central directory entry");
  const auto extra_length = c.read<std::uint16_t>(at + 30, "central directory entry");
  const auto comment_length = c.read<std::uint16_t>(at + 32, "central directory entry");
  std::uint64_t local = c.read<std::uint32_t>(at + 42, "central directory entry");
  c.require(at + 46, std::uint64_t{name_length} + extra_length + comment_length, "central directory entry name");
  e.name.assign(reinterpret_cast<const char*>(bytes + at + 46), name_length);
  if (flags & 1u) throw FormatError(source + ": zip entry '" + e.name + "' is encrypted");
  const std::uint64_t extra = at + 46 + name_length;
  read_zip64_extra(c, extra, extra + extra_length, e.name, source, uncompressed, compressed, local);
  if (e.method == 0 && compressed != uncompressed)
    throw FormatError(source + ": zip entry '" + e.name + "' is stored but its sizes differ");
  e.size = uncompressed;
  if (c.read<std::uint32_t>(local, "local header") != kLocalHeader)
    throw FormatError(source + ": zip entry '" + e.name + "' local header at offset " + std::to_string(local) +
                      " has a wrong signature");
  const auto local_name = c.read<std::uint16_t>(local + 26, "local header");
  const auto local_extra = c.read<std::uint16_t>(local + 28, "local header");
  e.data_offset = local + 30 + local_name + local_extra;
  c.require(e.data_offset, compressed, "entry '" + e.name + "' data");
  at += 46 + std::uint64_t{name_length} + extra_length + comment_length;
  return e;
}

}  // namespace

ZipArchive::ZipArchive(const std::uint8_t* bytes, std::size_t size, std::string source)
    : bytes_(bytes), size_(size), source_(std::move(source)) {
  const Cursor c(bytes, size, source_);
  const Directory directory = find_directory(c, size, source_);
  std::uint64_t at = directory.offset;
  for (std::uint64_t i = 0; i < directory.count; ++i) entries_.push_back(read_entry(c, bytes, at, i, source_));
}

const ZipArchive::Entry* ZipArchive::find(const std::string& name) const {
  for (const Entry& e : entries_)
    if (e.name == name) return &e;
  return nullptr;
}

const std::uint8_t* ZipArchive::data(const Entry& entry) const {
  if (entry.method != 0)
    throw FormatError(source_ + ": zip entry '" + entry.name + "' is compressed (method " +
                      std::to_string(entry.method) + "); torch.save writes stored entries only");
  const std::uint8_t* p = bytes_ + entry.data_offset;
  if (model_io::crc32(p, entry.size) != entry.crc)
    throw FormatError(source_ + ": zip entry '" + entry.name + "' fails its CRC-32 check (corrupt)");
  return p;
}

}  // namespace lasernet::convert
