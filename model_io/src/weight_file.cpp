#include "lasernet/model_io/weight_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <set>

#include "lasernet/model_io/atomic_file.h"
#include "lasernet/model_io/crc32.h"
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/network_spec.h"

namespace lasernet::model_io {
namespace {

// Header field offsets (docs/weight-format.md).
constexpr std::size_t kVersionAt = 8, kEndianAt = 12, kFileLengthAt = 16, kConfigOffsetAt = 24, kConfigBytesAt = 32,
                      kTableOffsetAt = 40, kTensorCountAt = 48, kMetadataCrcAt = 56, kHeaderBytesAt = 60;
// Table entry field offsets.
constexpr std::size_t kNameLengthAt = 0, kDtypeAt = 4, kRankAt = 8, kDataCrcAt = 12, kDimsAt = 16, kDataOffsetAt = 48,
                      kByteLengthAt = 56, kNameOffsetAt = 64;

std::uint64_t align_up(std::uint64_t v, std::uint64_t a) { return (v + a - 1) / a * a; }

template <typename T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

template <typename T>
void store(std::vector<std::uint8_t>& bytes, std::size_t at, T v) {
  std::memcpy(bytes.data() + at, &v, sizeof(T));
}

// Overflow-safe a + b <= limit.
bool fits(std::uint64_t a, std::uint64_t b, std::uint64_t limit) { return a <= limit && b <= limit - a; }

std::uint32_t metadata_crc(const std::uint8_t* bytes, std::uint64_t names_end) {
  const std::uint32_t crc = crc32(bytes, kMetadataCrcAt);
  return crc32(bytes + kHeaderBytes, names_end - kHeaderBytes, crc);
}

// Checks a tensor list against the parameters the configuration implies; shared by writer and reader.
void check_against_config(const std::string& source, const ModelConfig& config,
                          const std::vector<std::pair<std::string, std::vector<std::int64_t>>>& tensors) {
  std::set<std::string> seen;
  for (const auto& [name, shape] : tensors)
    if (!seen.insert(name).second) throw FormatError(source + ": tensor '" + name + "' appears twice");
  const std::vector<ParameterSpec> expected = expected_parameters(graph_spec(config));
  std::set<std::string> expected_names;
  for (const ParameterSpec& p : expected) expected_names.insert(p.name);
  for (const auto& [name, shape] : tensors)
    if (!expected_names.count(name))
      throw FormatError(source + ": tensor '" + name + "' is not a parameter of the model configuration");
  for (const ParameterSpec& p : expected) {
    const auto it = std::find_if(tensors.begin(), tensors.end(), [&](const auto& t) { return t.first == p.name; });
    if (it == tensors.end()) throw FormatError(source + ": tensor '" + p.name + "' is missing");
    if (it->second != p.shape)
      throw FormatError(source + ": tensor '" + p.name + "' has shape " + shape_to_string(it->second) +
                        ", the model configuration implies " + shape_to_string(p.shape));
  }
}

// A NaN or infinite weight makes every output it reaches NaN, which the detector would report as
// no detections at all; such a file is refused by name instead. Returns an empty string when all
// are finite.
std::string non_finite_element(const std::string& tensor, const float* data, std::uint64_t count) {
  for (std::uint64_t i = 0; i < count; ++i) {
    float v;
    std::memcpy(&v, data + i, sizeof v);
    if (!std::isfinite(v))
      return "tensor '" + tensor + "' element " + std::to_string(i) + " (of " + std::to_string(count) + ") is " +
             (std::isnan(v) ? "NaN"
              : v > 0       ? "+inf"
                            : "-inf") +
             ": weights must be finite";
  }
  return {};
}

}  // namespace

std::int64_t TensorView::numel() const {
  std::int64_t n = 1;
  for (std::int64_t d : shape) n *= d;
  return n;
}

// Owns the file's bytes: a read-only private mapping, or an aligned heap copy.
class WeightFile::Storage {
 public:
  static std::shared_ptr<const Storage> map(const std::string& path) {
    // O_NONBLOCK: opening a FIFO without a writer would otherwise block forever; only regular
    // files are mapped, so nothing is ever read through the flag.
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) throw FormatError(path + ": cannot open: " + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd);
      throw FormatError(path + ": not a regular file (a weight file is memory-mapped)");
    }
    auto storage = std::shared_ptr<Storage>(new Storage());
    storage->size_ = static_cast<std::size_t>(st.st_size);
    if (storage->size_ > 0) {
      void* p = ::mmap(nullptr, storage->size_, PROT_READ, MAP_PRIVATE, fd, 0);
      if (p == MAP_FAILED) {
        ::close(fd);
        throw FormatError(path + ": cannot memory-map: " + std::strerror(errno));
      }
      storage->data_ = static_cast<const std::uint8_t*>(p);
      storage->mapped_ = true;
    }
    ::close(fd);
    return storage;
  }

  static std::shared_ptr<const Storage> copy(const std::uint8_t* bytes, std::size_t size) {
    auto storage = std::shared_ptr<Storage>(new Storage());
    storage->size_ = size;
    if (size > 0) {
      void* p = std::aligned_alloc(kTensorAlignment, align_up(size, kTensorAlignment));
      if (p == nullptr) throw std::bad_alloc();
      std::memcpy(p, bytes, size);
      storage->data_ = static_cast<const std::uint8_t*>(p);
    }
    return storage;
  }

  ~Storage() {
    if (data_ == nullptr) return;
    if (mapped_)
      ::munmap(const_cast<std::uint8_t*>(data_), size_);
    else
      std::free(const_cast<std::uint8_t*>(data_));
  }
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;

  const std::uint8_t* data() const { return data_; }
  std::size_t size() const { return size_; }

 private:
  Storage() = default;
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
  bool mapped_ = false;
};

const char* quantized_type_name(QuantizedType type) { return type == QuantizedType::kS8 ? "s8" : "u8"; }

namespace {

// Why a scale cannot be used, or an empty string: the engine divides by it and multiplies every
// quantized value by it, so 0, a negative, a NaN or an infinity would make every value it
// reaches 0, NaN or infinite.
std::string scale_problem(const std::string& value, const float* scales, std::uint64_t count) {
  if (count == 0) return "activation scale '" + value + "' has no scales";
  for (std::uint64_t i = 0; i < count; ++i) {
    float scale;
    std::memcpy(&scale, scales + i, sizeof scale);
    if (std::isfinite(scale) && scale > 0.0f) continue;
    char text[64];
    std::snprintf(text, sizeof text, "%g", static_cast<double>(scale));
    return "activation scale '" + value + "' element " + std::to_string(i) + " (of " + std::to_string(count) + ") is " +
           text + ": a scale must be finite and positive";
  }
  return {};
}

// One table entry to lay out: a parameter or an activation scale record.
struct EntryToWrite {
  const std::string* name;
  std::uint32_t dtype;
  std::vector<std::int64_t> shape;
  const float* data;
};

}  // namespace

std::vector<std::uint8_t> serialize_weight_file(const std::string& config_json,
                                                const std::vector<TensorToWrite>& tensors,
                                                const std::vector<ActivationScale>& scales) {
  const ModelConfig config = parse_model_config(config_json, "weight file to write");
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> listing;
  for (const TensorToWrite& t : tensors) {
    if (t.shape.size() > kMaxRank)
      throw FormatError("weight file to write: tensor '" + t.name + "' has rank " + std::to_string(t.shape.size()) +
                        ", at most 4 is supported");
    if (t.name.empty() || t.name.size() > kMaxNameBytes)
      throw FormatError("weight file to write: a tensor name must have 1 to 4096 bytes");
    listing.emplace_back(t.name, t.shape);
  }
  check_against_config("weight file to write", config, listing);
  for (const TensorToWrite& t : tensors) {
    std::uint64_t numel = 1;
    for (std::int64_t d : t.shape) numel *= static_cast<std::uint64_t>(d);
    const std::string problem = non_finite_element(t.name, t.data, numel);
    if (!problem.empty()) throw FormatError("weight file to write: " + problem);
  }
  std::set<std::string> scaled;
  for (const ActivationScale& a : scales) {
    if (a.value.empty() || a.value.size() > kMaxNameBytes)
      throw FormatError("weight file to write: an activation name must have 1 to 4096 bytes");
    if (!scaled.insert(a.value).second)
      throw FormatError("weight file to write: activation scale '" + a.value + "' appears twice");
    const std::string problem = scale_problem(a.value, a.scales.data(), a.scales.size());
    if (!problem.empty()) throw FormatError("weight file to write: " + problem);
  }

  std::vector<EntryToWrite> entries;
  for (const TensorToWrite& t : tensors) entries.push_back({&t.name, kDtypeFloat32, t.shape, t.data});
  for (const ActivationScale& a : scales)
    entries.push_back({&a.value,
                       a.type == QuantizedType::kS8 ? kDtypeActivationScaleS8 : kDtypeActivationScaleU8,
                       {static_cast<std::int64_t>(a.scales.size())},
                       a.scales.data()});

  const std::uint64_t table_offset = align_up(kHeaderBytes + config_json.size(), 8);
  std::uint64_t names_end = table_offset + kTableEntryBytes * entries.size();
  for (const EntryToWrite& t : entries) names_end += t.name->size();
  std::uint64_t end = names_end;
  std::vector<std::uint64_t> data_offsets;
  for (const EntryToWrite& t : entries) {
    end = align_up(end, kTensorAlignment);
    data_offsets.push_back(end);
    std::uint64_t numel = 1;
    for (std::int64_t d : t.shape) numel *= static_cast<std::uint64_t>(d);
    end += numel * sizeof(float);
  }

  std::vector<std::uint8_t> bytes(end, 0);
  std::memcpy(bytes.data(), kWeightMagic, sizeof(kWeightMagic));
  store<std::uint32_t>(bytes, kVersionAt, scales.empty() ? 1u : kWeightFormatVersion);
  store<std::uint32_t>(bytes, kEndianAt, kEndianMarker);
  store<std::uint64_t>(bytes, kFileLengthAt, end);
  store<std::uint64_t>(bytes, kConfigOffsetAt, kHeaderBytes);
  store<std::uint64_t>(bytes, kConfigBytesAt, config_json.size());
  store<std::uint64_t>(bytes, kTableOffsetAt, table_offset);
  store<std::uint64_t>(bytes, kTensorCountAt, entries.size());
  store<std::uint32_t>(bytes, kHeaderBytesAt, static_cast<std::uint32_t>(kHeaderBytes));
  std::memcpy(bytes.data() + kHeaderBytes, config_json.data(), config_json.size());

  std::uint64_t name_at = table_offset + kTableEntryBytes * entries.size();
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const EntryToWrite& t = entries[i];
    const std::size_t entry = table_offset + kTableEntryBytes * i;
    std::uint64_t numel = 1;
    for (std::int64_t d : t.shape) numel *= static_cast<std::uint64_t>(d);
    const std::uint64_t byte_length = numel * sizeof(float);
    if (byte_length > 0) std::memcpy(bytes.data() + data_offsets[i], t.data, byte_length);
    store<std::uint32_t>(bytes, entry + kNameLengthAt, static_cast<std::uint32_t>(t.name->size()));
    store<std::uint32_t>(bytes, entry + kDtypeAt, t.dtype);
    store<std::uint32_t>(bytes, entry + kRankAt, static_cast<std::uint32_t>(t.shape.size()));
    store<std::uint32_t>(bytes, entry + kDataCrcAt, crc32(bytes.data() + data_offsets[i], byte_length));
    for (std::size_t d = 0; d < t.shape.size(); ++d)
      store<std::uint64_t>(bytes, entry + kDimsAt + 8 * d, static_cast<std::uint64_t>(t.shape[d]));
    store<std::uint64_t>(bytes, entry + kDataOffsetAt, data_offsets[i]);
    store<std::uint64_t>(bytes, entry + kByteLengthAt, byte_length);
    store<std::uint64_t>(bytes, entry + kNameOffsetAt, name_at);
    std::memcpy(bytes.data() + name_at, t.name->data(), t.name->size());
    name_at += t.name->size();
  }
  store<std::uint32_t>(bytes, kMetadataCrcAt, metadata_crc(bytes.data(), names_end));
  return bytes;
}

void write_weight_file(const std::string& path, const std::string& config_json,
                       const std::vector<TensorToWrite>& tensors, const std::vector<ActivationScale>& scales) {
  const std::vector<std::uint8_t> bytes = serialize_weight_file(config_json, tensors, scales);
  try {
    write_file_atomically(path, bytes.data(), bytes.size());
  } catch (const std::runtime_error& e) {
    throw FormatError(e.what());
  }
}

WeightFile WeightFile::open(const std::string& path) { return WeightFile(Storage::map(path), path); }

WeightFile WeightFile::from_bytes(const std::uint8_t* bytes, std::size_t size, const std::string& source) {
  return WeightFile(Storage::copy(bytes, size), source);
}

std::vector<TensorToWrite> tensors_to_write(const WeightFile& file) {
  std::vector<TensorToWrite> tensors;
  for (const TensorView& t : file.tensors()) tensors.push_back({t.name, t.shape, t.data});
  return tensors;
}

const TensorView& WeightFile::tensor(const std::string& name) const {
  const auto it = index_.find(name);
  if (it == index_.end()) throw FormatError(source_ + ": tensor '" + name + "' is missing");
  return tensors_[it->second];
}

namespace {

// Where the header says the configuration, the tensor table and the names are, once every field
// has been checked against the file's size and the metadata checksum.
struct Layout {
  std::uint64_t config_offset = 0, config_bytes = 0, table_offset = 0, count = 0, names_end = 0;
};

[[noreturn]] void refuse(const std::string& source, const std::string& what) {
  throw FormatError(source + ": " + what);
}

std::string field_problem(const char* name, std::uint64_t found, const std::string& expected) {
  return std::string("header field ") + name + " is " + std::to_string(found) + ", expected " + expected;
}

void check_header_fields(const std::uint8_t* b, std::uint64_t size, const std::string& source) {
  if (size < kHeaderBytes)
    refuse(source, "file is " + std::to_string(size) + " bytes, shorter than the 64-byte header (truncated?)");
  if (std::memcmp(b, kWeightMagic, sizeof(kWeightMagic)) != 0)
    refuse(source, "not a lasernet weight file (magic at offset 0 is not \"LNWEIGHT\")");
  const auto version = load<std::uint32_t>(b + kVersionAt);
  if (version != 1 && version != kWeightFormatVersion)
    refuse(source, field_problem("version", version, "1 or 2 (this reader's format versions)"));
  const auto endian = load<std::uint32_t>(b + kEndianAt);
  if (endian != kEndianMarker)
    refuse(source, endian == __builtin_bswap32(kEndianMarker) ? "file was written with the other byte order"
                                                              : field_problem("endian_marker", endian, "0x0A0B0C0D"));
  if (load<std::uint32_t>(b + kHeaderBytesAt) != kHeaderBytes)
    refuse(source, field_problem("header_bytes", load<std::uint32_t>(b + kHeaderBytesAt), "64"));
  const auto file_length = load<std::uint64_t>(b + kFileLengthAt);
  if (file_length != size)
    refuse(source, "header says the file has " + std::to_string(file_length) + " bytes but it has " +
                       std::to_string(size) + (size < file_length ? " (truncated)" : " (trailing bytes)"));
}

Layout read_layout(const std::uint8_t* b, std::uint64_t size, const std::string& source) {
  check_header_fields(b, size, source);
  Layout l;
  l.config_offset = load<std::uint64_t>(b + kConfigOffsetAt);
  l.config_bytes = load<std::uint64_t>(b + kConfigBytesAt);
  if (l.config_offset != kHeaderBytes) refuse(source, field_problem("config_offset", l.config_offset, "64"));
  if (!fits(l.config_offset, l.config_bytes, size))
    refuse(source, field_problem("config_bytes", l.config_bytes,
                                 "at most " + std::to_string(size - l.config_offset) + " (the file's end)"));
  l.table_offset = load<std::uint64_t>(b + kTableOffsetAt);
  if (l.table_offset != align_up(l.config_offset + l.config_bytes, 8))
    refuse(source, field_problem("table_offset", l.table_offset,
                                 std::to_string(align_up(l.config_offset + l.config_bytes, 8))));
  l.count = load<std::uint64_t>(b + kTensorCountAt);
  if (l.table_offset > size || l.count > (size - l.table_offset) / kTableEntryBytes)
    refuse(source, field_problem("tensor_count", l.count, "a table that fits in the file"));
  l.names_end = l.table_offset + l.count * kTableEntryBytes;
  for (std::uint64_t i = 0; i < l.count; ++i) {
    const std::uint8_t* e = b + l.table_offset + i * kTableEntryBytes;
    const auto name_length = load<std::uint32_t>(e + kNameLengthAt);
    const auto name_offset = load<std::uint64_t>(e + kNameOffsetAt);
    const std::string which = "tensor table entry " + std::to_string(i) + " (at offset " +
                              std::to_string(l.table_offset + i * kTableEntryBytes) + ")";
    if (name_length == 0 || name_length > kMaxNameBytes)
      refuse(source, which + ": name_length is " + std::to_string(name_length) + ", expected 1 to 4096");
    if (name_offset != l.names_end)
      refuse(source,
             which + ": name_offset is " + std::to_string(name_offset) + ", expected " + std::to_string(l.names_end));
    if (!fits(name_offset, name_length, size))
      refuse(source, which + ": name runs past the end of the file (truncated?)");
    l.names_end += name_length;
  }
  const auto stored_crc = load<std::uint32_t>(b + kMetadataCrcAt);
  const std::uint32_t computed_crc = metadata_crc(b, l.names_end);
  if (stored_crc != computed_crc)
    refuse(source, "metadata checksum mismatch (header, config or tensor table is corrupt): stored " +
                       std::to_string(stored_crc) + ", computed " + std::to_string(computed_crc));
  return l;
}

// One table entry as a view into the file, checked: dtype, rank, sizes, alignment, order (data
// never overlaps what precedes it, `data_floor`), bounds, checksum, finiteness. An activation scale
// record (version 2) is checked as a float32 tensor of shape [channels] or [1]; `dtype` returns
// its code.
TensorView read_entry(const std::uint8_t* b, std::uint64_t size, const std::uint8_t* e, std::uint64_t& data_floor,
                      std::uint32_t version, std::uint32_t& dtype, const std::string& source) {
  TensorView view;
  view.name.assign(reinterpret_cast<const char*>(b + load<std::uint64_t>(e + kNameOffsetAt)),
                   load<std::uint32_t>(e + kNameLengthAt));
  dtype = load<std::uint32_t>(e + kDtypeAt);
  const bool scale_record = dtype == kDtypeActivationScaleU8 || dtype == kDtypeActivationScaleS8;
  const std::string which = (scale_record ? "activation scale '" : "tensor '") + view.name + "'";
  if (scale_record && version < 2)
    refuse(source, which + ": dtype code " + std::to_string(dtype) +
                       " (an activation scale) needs format version 2, "
                       "the header says 1");
  if (dtype != kDtypeFloat32 && !scale_record)
    refuse(source, which + ": dtype code " + std::to_string(dtype) + ", expected 1 (float32)" +
                       (version >= 2 ? ", 3 or 4 (activation scales)" : ""));
  const auto rank = load<std::uint32_t>(e + kRankAt);
  if (rank > kMaxRank) refuse(source, which + ": rank " + std::to_string(rank) + ", at most 4 is supported");
  std::uint64_t numel = 1;
  for (std::uint32_t d = 0; d < rank; ++d) {
    const auto dim = load<std::uint64_t>(e + kDimsAt + 8 * d);
    if (dim > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) || (dim != 0 && numel > size / dim))
      refuse(source, which + ": dimension " + std::to_string(d) + " is " + std::to_string(dim) +
                         ", more data than the file holds");
    numel *= dim;
    view.shape.push_back(static_cast<std::int64_t>(dim));
  }
  const auto data_offset = load<std::uint64_t>(e + kDataOffsetAt);
  const auto byte_length = load<std::uint64_t>(e + kByteLengthAt);
  if (byte_length != numel * sizeof(float))
    refuse(source, which + ": byte_length is " + std::to_string(byte_length) + ", its shape " +
                       shape_to_string(view.shape) + " needs " + std::to_string(numel * sizeof(float)));
  if (data_offset % kTensorAlignment != 0)
    refuse(source, which + ": data_offset " + std::to_string(data_offset) + " is not 64-byte aligned");
  if (data_offset < data_floor)
    refuse(source, which + ": data_offset " + std::to_string(data_offset) +
                       " overlaps what precedes it (expected >= " + std::to_string(data_floor) + ")");
  if (!fits(data_offset, byte_length, size))
    refuse(source, which + ": data [" + std::to_string(data_offset) + ", +" + std::to_string(byte_length) +
                       ") runs past the end of the file at " + std::to_string(size));
  if (crc32(b + data_offset, byte_length) != load<std::uint32_t>(e + kDataCrcAt))
    refuse(source, which + ": data checksum mismatch (corrupt data)");
  if (scale_record) {
    if (view.shape.size() != 1)
      refuse(source, which + ": shape " + shape_to_string(view.shape) + ", expected [channels] or [1]");
    const std::string problem = scale_problem(view.name, reinterpret_cast<const float*>(b + data_offset), numel);
    if (!problem.empty()) refuse(source, problem);
  } else {
    const std::string problem = non_finite_element(view.name, reinterpret_cast<const float*>(b + data_offset), numel);
    if (!problem.empty()) refuse(source, problem);
  }
  data_floor = data_offset + byte_length;
  view.data = reinterpret_cast<const float*>(b + data_offset);
  return view;
}

}  // namespace

WeightFile::WeightFile(std::shared_ptr<const Storage> storage, const std::string& source)
    : storage_(std::move(storage)), source_(source), size_(storage_->size()) {
  const std::uint8_t* b = storage_->data();
  const Layout layout = read_layout(b, size_, source_);
  config_ =
      parse_model_config(std::string(reinterpret_cast<const char*>(b + layout.config_offset), layout.config_bytes),
                         source_ + " (embedded config)");
  std::uint64_t data_floor = layout.names_end;
  const auto version = load<std::uint32_t>(b + kVersionAt);
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> listing;
  std::set<std::string> scaled;
  for (std::uint64_t i = 0; i < layout.count; ++i) {
    std::uint32_t dtype = 0;
    TensorView view =
        read_entry(b, size_, b + layout.table_offset + i * kTableEntryBytes, data_floor, version, dtype, source_);
    if (dtype != kDtypeFloat32) {
      if (!scaled.insert(view.name).second) refuse(source_, "activation scale '" + view.name + "' appears twice");
      std::vector<float> values(static_cast<std::size_t>(view.numel()));
      std::memcpy(values.data(), view.data, values.size() * sizeof(float));
      scales_.push_back(
          {view.name, dtype == kDtypeActivationScaleS8 ? QuantizedType::kS8 : QuantizedType::kU8, std::move(values)});
      continue;
    }
    listing.emplace_back(view.name, view.shape);
    index_.emplace(view.name, tensors_.size());
    tensors_.push_back(std::move(view));
  }
  check_against_config(source_, config_, listing);
}

}  // namespace lasernet::model_io
