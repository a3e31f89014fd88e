#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lasernet::convert {

// A read-only view of a zip archive in memory, as torch.save writes it: uncompressed ("stored")
// entries, zip64 when large. Every offset is checked against the buffer; compressed entries,
// encrypted entries and multi-disk archives are refused by name.
class ZipArchive {
 public:
  struct Entry {
    std::string name;
    std::uint64_t data_offset = 0;
    std::uint64_t size = 0;
    std::uint32_t crc = 0;
    std::uint16_t method = 0;
  };

  // `bytes` must outlive the archive. Throws FormatError.
  ZipArchive(const std::uint8_t* bytes, std::size_t size, std::string source);

  const std::vector<Entry>& entries() const { return entries_; }
  // Null when absent.
  const Entry* find(const std::string& name) const;
  // The entry's bytes after checking its method and CRC-32.
  const std::uint8_t* data(const Entry& entry) const;

 private:
  const std::uint8_t* bytes_;
  std::size_t size_;
  std::string source_;
  std::vector<Entry> entries_;
};

}  // namespace lasernet::convert
