#include "lasernet/detector/lzf.h"

#include <cstring>

#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {

void lzf_decompress(const std::uint8_t* in, std::size_t in_size, std::uint8_t* out, std::size_t out_size,
                    const std::string& source) {
  std::size_t ip = 0, op = 0;
  const auto fail = [&](std::size_t at, const std::string& what) {
    throw model_io::FormatError(source + ": LZF data at byte " + std::to_string(at) + ": " + what);
  };
  while (ip < in_size) {
    const std::size_t at = ip;
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {  // a run of ctrl + 1 literal bytes
      const std::size_t length = ctrl + 1;
      if (length > in_size - ip)
        fail(at, "a literal run of " + std::to_string(length) + " bytes passes the end of the input");
      if (length > out_size - op)
        fail(at, "a literal run writes past the " + std::to_string(out_size) + " bytes expected");
      std::memcpy(out + op, in + ip, length);
      ip += length, op += length;
      continue;
    }
    // A back-reference: length (ctrl >> 5) + 2, extended by a byte when the 3-bit field is 7, and
    // distance ((ctrl & 31) << 8 | next byte) + 1 behind the output.
    std::size_t length = ctrl >> 5;
    if (length == 7) {
      if (ip >= in_size) fail(at, "a back-reference's length byte is missing");
      length += in[ip++];
    }
    if (ip >= in_size) fail(at, "a back-reference's distance byte is missing");
    const std::size_t distance = (static_cast<std::size_t>(ctrl & 31) << 8 | in[ip++]) + 1;
    length += 2;
    if (distance > op)
      fail(at,
           "a back-reference reaches " + std::to_string(distance) + " bytes behind the output's " + std::to_string(op));
    if (length > out_size - op)
      fail(at, "a back-reference writes past the " + std::to_string(out_size) + " bytes expected");
    // Byte by byte: a reference may overlap the bytes it produces (distance < length repeats them).
    for (std::size_t i = 0; i < length; ++i, ++op) out[op] = out[op - distance];
  }
  if (op != out_size) {
    throw model_io::FormatError(source + ": LZF data ends after " + std::to_string(op) + " bytes of the " +
                                std::to_string(out_size) + " expected");
  }
}

}  // namespace lasernet::detector
