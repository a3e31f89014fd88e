#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "lasernet/model_io/crc32.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::convert::testing {

// The FormatError message `f` throws, or "no error".
template <typename F>
std::string format_error_of(F&& f) {
  try {
    f();
  } catch (const model_io::FormatError& e) {
    return e.what();
  }
  return "no error";
}

// Emits pickle opcodes, enough to write the programs torch.save writes and the ones it must refuse.
class PickleWriter {
 public:
  PickleWriter& proto(int v) { return op(0x80).byte(v); }
  PickleWriter& op(std::uint8_t code) { return byte(code); }
  PickleWriter& byte(int v) {
    bytes.push_back(static_cast<std::uint8_t>(v));
    return *this;
  }
  PickleWriter& u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) byte((v >> (8 * i)) & 0xFF);
    return *this;
  }
  PickleWriter& str(const std::string& s) {
    op('X').u32(static_cast<std::uint32_t>(s.size()));
    bytes.insert(bytes.end(), s.begin(), s.end());
    return *this;
  }
  PickleWriter& global(const std::string& module, const std::string& name) {
    op('c');
    for (char c : module + "\n" + name + "\n") byte(c);
    return *this;
  }
  PickleWriter& integer(int v) { return op('J').u32(static_cast<std::uint32_t>(v)); }
  PickleWriter& mark() { return op('('); }
  PickleWriter& tuple() { return op('t'); }
  PickleWriter& stop() { return op('.'); }

  // torch._utils._rebuild_tensor_v2(storage, offset, size, stride, False, OrderedDict()) with the
  // storage as persistent id ('storage', torch.<type>, key, 'cpu', numel).
  PickleWriter& tensor(const std::string& storage_type, const std::string& key, int numel, int offset,
                       const std::vector<int>& size, const std::vector<int>& stride) {
    global("torch._utils", "_rebuild_tensor_v2");
    mark().mark().str("storage").global("torch", storage_type).str(key).str("cpu").integer(numel).tuple().op('Q');
    integer(offset);
    mark();
    for (int s : size) integer(s);
    tuple().mark();
    for (int s : stride) integer(s);
    tuple();
    op(0x89).global("collections", "OrderedDict").op(')').op('R').tuple().op('R');
    return *this;
  }

  std::vector<std::uint8_t> bytes;
};

// A zip archive of stored entries, laid out like torch.save's (without its alignment padding).
inline std::vector<std::uint8_t> make_zip(const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& files,
                                          std::uint16_t method = 0) {
  std::vector<std::uint8_t> out, directory;
  auto put = [](std::vector<std::uint8_t>& v, std::uint64_t value, int bytes) {
    for (int i = 0; i < bytes; ++i) v.push_back(static_cast<std::uint8_t>(value >> (8 * i)));
  };
  for (const auto& [name, data] : files) {
    const std::uint32_t crc = model_io::crc32(data.data(), data.size());
    const std::size_t local = out.size();
    put(out, 0x04034b50u, 4);
    put(out, 20, 2), put(out, 0, 2), put(out, method, 2), put(out, 0, 4);
    put(out, crc, 4), put(out, data.size(), 4), put(out, data.size(), 4);
    put(out, name.size(), 2), put(out, 0, 2);
    out.insert(out.end(), name.begin(), name.end());
    out.insert(out.end(), data.begin(), data.end());
    put(directory, 0x02014b50u, 4);
    put(directory, 20, 2), put(directory, 20, 2), put(directory, 0, 2), put(directory, method, 2), put(directory, 0, 4);
    put(directory, crc, 4), put(directory, data.size(), 4), put(directory, data.size(), 4);
    put(directory, name.size(), 2), put(directory, 0, 2), put(directory, 0, 2), put(directory, 0, 2),
        put(directory, 0, 2);
    put(directory, 0, 4), put(directory, local, 4);
    directory.insert(directory.end(), name.begin(), name.end());
  }
  const std::size_t directory_at = out.size();
  out.insert(out.end(), directory.begin(), directory.end());
  put(out, 0x06054b50u, 4);
  put(out, 0, 2), put(out, 0, 2), put(out, files.size(), 2), put(out, files.size(), 2);
  put(out, directory.size(), 4), put(out, directory_at, 4), put(out, 0, 2);
  return out;
}

inline std::vector<std::uint8_t> floats_as_bytes(const std::vector<float>& v) {
  std::vector<std::uint8_t> b(v.size() * sizeof(float));
  std::memcpy(b.data(), v.data(), b.size());
  return b;
}

}  // namespace lasernet::convert::testing
