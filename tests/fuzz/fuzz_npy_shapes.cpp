// The .npy reader's shape tuple and size arithmetic: the input's first line is the text between
// the parentheses of a well-formed header's 'shape', the rest the array data, so the fuzzer spends
// its time on dimensions (huge, zero, many, malformed) instead of rediscovering the magic.
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::size_t newline = input.find('\n');
  const std::string shape = input.substr(0, newline == std::string::npos ? input.size() : newline);
  const std::string body = newline == std::string::npos ? "" : input.substr(newline + 1);
  if (shape.size() > 60000) return 0;  // a version-1 header holds 65535 bytes
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + shape + "), }";
  header.append(63 - (10 + header.size()) % 64, ' ');
  header += '\n';
  std::vector<std::uint8_t> file = {0x93,
                                    'N',
                                    'U',
                                    'M',
                                    'P',
                                    'Y',
                                    1,
                                    0,
                                    static_cast<std::uint8_t>(header.size() & 0xFF),
                                    static_cast<std::uint8_t>(header.size() >> 8)};
  file.insert(file.end(), header.begin(), header.end());
  file.insert(file.end(), body.begin(), body.end());
  try {
    const lasernet::model_io::NpyArray array = lasernet::model_io::parse_npy(file.data(), file.size(), "fuzz");
    std::uint64_t count = 1;
    for (std::int64_t d : array.shape) count *= static_cast<std::uint64_t>(d);
    if (count != array.data.size() || count * 4 != body.size()) __builtin_trap();
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
