#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace lasernet::detector {

// Decompresses an LZF stream (liblzf's format, which PCD's binary_compressed data uses) into
// exactly `out_size` bytes at `out`. Throws model_io::FormatError naming `source` and the input
// offset when a literal run or a back-reference would read past the input, reach before the start
// of the output or write past its end, and when the stream ends short of `out_size` bytes.
void lzf_decompress(const std::uint8_t* in, std::size_t in_size, std::uint8_t* out, std::size_t out_size,
                    const std::string& source);

}  // namespace lasernet::detector
