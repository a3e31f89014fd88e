#include "lasernet/model_io/npy.h"

#include <cstring>
#include <limits>

#include "lasernet/model_io/atomic_file.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::model_io {
namespace {

// Value of `key` in the header's Python dict literal, e.g. 'descr': '<f4' gives "'<f4'".
std::string dict_value(const std::string& header, const std::string& key, const std::string& source) {
  const std::string quoted = "'" + key + "'";
  const std::size_t at = header.find(quoted);
  if (at == std::string::npos) throw FormatError(source + ": .npy header has no '" + key + "' entry");
  std::size_t p = header.find(':', at + quoted.size());
  if (p == std::string::npos) throw FormatError(source + ": .npy header entry '" + key + "' has no value");
  ++p;
  while (p < header.size() && header[p] == ' ') ++p;
  std::size_t end = p;
  if (p < header.size() && header[p] == '(') {
    end = header.find(')', p);
    if (end == std::string::npos) throw FormatError(source + ": .npy header 'shape' tuple is not closed");
    ++end;
  } else if (p < header.size() && header[p] == '\'') {
    end = header.find('\'', p + 1);
    if (end == std::string::npos) throw FormatError(source + ": .npy header entry '" + key + "' is not closed");
    ++end;
  } else {
    while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  }
  return header.substr(p, end - p);
}

std::vector<std::int64_t> parse_shape(const std::string& tuple, const std::string& source) {
  std::vector<std::int64_t> shape;
  std::size_t p = 1;
  while (p < tuple.size()) {
    while (p < tuple.size() && (tuple[p] == ' ' || tuple[p] == ',')) ++p;
    if (p >= tuple.size() || tuple[p] == ')') break;
    std::int64_t v = 0;
    bool digits = false;
    while (p < tuple.size() && tuple[p] >= '0' && tuple[p] <= '9') {
      if (v > (std::numeric_limits<std::int64_t>::max() - 9) / 10)
        throw FormatError(source + ": .npy shape " + tuple + " has a dimension too large");
      v = v * 10 + (tuple[p] - '0');
      ++p;
      digits = true;
    }
    if (!digits) throw FormatError(source + ": .npy shape " + tuple + " is not a tuple of integers");
    shape.push_back(v);
  }
  return shape;
}

}  // namespace

NpyArray parse_npy(const std::uint8_t* bytes, std::size_t size, const std::string& source) {
  static const unsigned char magic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (size < 10 || std::memcmp(bytes, magic, 6) != 0)
    throw FormatError(source + ": not a .npy file (no \\x93NUMPY magic)");
  const int major = bytes[6];
  std::size_t header_len = 0, header_at = 0;
  if (major == 1) {
    header_len = bytes[8] | (bytes[9] << 8);
    header_at = 10;
  } else if (major == 2 || major == 3) {
    if (size < 12) throw FormatError(source + ": .npy header is truncated");
    header_len = static_cast<std::size_t>(bytes[8]) | (static_cast<std::size_t>(bytes[9]) << 8) |
                 (static_cast<std::size_t>(bytes[10]) << 16) | (static_cast<std::size_t>(bytes[11]) << 24);
    header_at = 12;
  } else {
    throw FormatError(source + ": .npy format version " + std::to_string(major) + " is not supported (1 to 3)");
  }
  if (header_len > size - header_at) throw FormatError(source + ": .npy header is truncated");
  const std::string header(reinterpret_cast<const char*>(bytes + header_at), header_len);
  const std::string descr = dict_value(header, "descr", source);
  const std::string fortran = dict_value(header, "fortran_order", source);
  if (fortran != "False") throw FormatError(source + ": .npy array is in Fortran order; save it C-contiguous");
  std::size_t element = 0;
  if (descr == "'<f4'")
    element = 4;
  else if (descr == "'<f8'")
    element = 8;
  else
    throw FormatError(source + ": .npy dtype " + descr + " is not supported (expected '<f4' or '<f8')");
  NpyArray array;
  array.shape = parse_shape(dict_value(header, "shape", source), source);
  const std::size_t data_at = header_at + header_len;
  std::uint64_t count = 1;
  for (std::int64_t d : array.shape) {
    if (d != 0 && count > (size / element) / static_cast<std::uint64_t>(d))
      throw FormatError(source + ": .npy shape holds more data than the file");
    count *= static_cast<std::uint64_t>(d);
  }
  if (count * element != size - data_at)
    throw FormatError(source + ": .npy data is " + std::to_string(size - data_at) + " bytes, its shape needs " +
                      std::to_string(count * element) + (count * element > size - data_at ? " (truncated)" : ""));
  array.data.resize(count);
  if (count == 0) return array;
  if (element == 4) {
    std::memcpy(array.data.data(), bytes + data_at, count * 4);
  } else {
    for (std::size_t i = 0; i < count; ++i) {
      double v;
      std::memcpy(&v, bytes + data_at + 8 * i, 8);
      array.data[i] = static_cast<float>(v);
    }
  }
  return array;
}

NpyArray read_npy(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  return parse_npy(bytes.data(), bytes.size(), path);
}

void write_npy(const std::string& path, const std::vector<std::int64_t>& shape, const float* data) {
  std::string dims;
  std::uint64_t count = 1;
  for (std::size_t i = 0; i < shape.size(); ++i) {
    dims += (i ? ", " : "") + std::to_string(shape[i]);
    count *= static_cast<std::uint64_t>(shape[i]);
  }
  if (shape.size() == 1) dims += ",";  // Python's one-element tuple
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Header padded with spaces and a newline so the data starts 64-byte aligned, as NumPy does.
  const std::size_t total = (10 + header.size() + 1 + 63) / 64 * 64;
  header.append(total - 10 - header.size() - 1, ' ');
  header += '\n';
  const unsigned char preamble[10] = {0x93,
                                      'N',
                                      'U',
                                      'M',
                                      'P',
                                      'Y',
                                      1,
                                      0,
                                      static_cast<unsigned char>(header.size() & 0xFF),
                                      static_cast<unsigned char>(header.size() >> 8)};
  std::string bytes(reinterpret_cast<const char*>(preamble), sizeof(preamble));
  bytes += header;
  bytes.append(reinterpret_cast<const char*>(data), count * sizeof(float));
  try {
    write_file_atomically(path, bytes);
  } catch (const std::runtime_error& e) {
    throw FormatError(e.what());
  }
}

}  // namespace lasernet::model_io
