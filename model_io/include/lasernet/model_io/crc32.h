#pragma once

#include <cstddef>
#include <cstdint>

namespace lasernet::model_io {

// CRC-32 (IEEE 802.3, the zlib/zip polynomial 0xEDB88320, reflected). Pass the previous result as
// `crc` to continue a running checksum.
std::uint32_t crc32(const void* data, std::size_t bytes, std::uint32_t crc = 0);

}  // namespace lasernet::model_io
