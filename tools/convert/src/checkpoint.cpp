#include "lasernet/convert/checkpoint.h"

#include <cstring>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

#include "lasernet/convert/pickle_reader.h"
#include "lasernet/convert/zip_archive.h"
#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"
#include "tensor_decode.h"
#include "utf8.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;
using Kind = PickleValue::Kind;

// Far above any LaserNet parameter; keeps a forged shape from asking for unbounded memory.
constexpr std::int64_t kMaxElements = std::int64_t{1} << 31;

bool checked_count(const std::vector<std::int64_t>& shape, std::int64_t& count) {
  count = 1;
  for (std::int64_t d : shape)
    if (d < 0 || __builtin_mul_overflow(count, d, &count) || count > kMaxElements) return false;
  return true;
}

std::string dims(const std::vector<std::int64_t>& v) {
  std::string s = "(";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + ")";
}

CheckpointTensor materialize(const std::string& name, const TensorRecord& t, const ZipArchive& zip,
                             const std::string& prefix, const std::string& source) {
  const std::string where = source + ": tensor '" + name + "'";
  const std::size_t width = dtype_bytes(t.storage_dtype);
  std::int64_t count = 0;
  if (!checked_count(t.shape, count)) throw FormatError(where + ": size " + dims(t.shape) + " is impossible");
  // The last element the view touches must lie inside the storage.
  std::int64_t last = t.offset;
  bool ok = t.offset >= 0;
  for (std::size_t d = 0; d < t.shape.size() && ok; ++d) {
    std::int64_t reach = 0;
    ok = t.stride[d] >= 0 && t.shape[d] > 0 && !__builtin_mul_overflow(t.shape[d] - 1, t.stride[d], &reach) &&
         !__builtin_add_overflow(last, reach, &last);
    if (t.shape[d] == 0) ok = true;
  }
  if (!ok || (count > 0 && last >= t.storage_numel))
    throw FormatError(where + ": offset " + std::to_string(t.offset) + ", size " + dims(t.shape) + " and stride " +
                      dims(t.stride) + " reach past its storage of " + std::to_string(t.storage_numel) + " elements");
  const ZipArchive::Entry* entry = zip.find(prefix + "/data/" + t.storage_key);
  if (entry == nullptr) throw FormatError(where + ": storage '" + prefix + "/data/" + t.storage_key + "' is missing");
  if (entry->size / width < static_cast<std::uint64_t>(t.storage_numel))
    throw FormatError(where + ": storage '" + entry->name + "' has " + std::to_string(entry->size) + " bytes, " +
                      std::to_string(t.storage_numel) + " " + t.storage_dtype + " elements need " +
                      std::to_string(t.storage_numel * static_cast<std::int64_t>(width)));
  CheckpointTensor out;
  out.name = name;
  out.shape = t.shape;
  out.dtype = t.storage_dtype;
  out.floating = dtype_is_floating(t.storage_dtype);
  const std::uint8_t* data = zip.data(*entry);
  if (out.floating) decode_strided(data, t.storage_dtype, t.offset, t.shape, t.stride, out.values);
  return out;
}

const PickleValue* dict_get(const PickleValue& dict, const std::string& key) {
  for (const auto& [k, v] : dict.entries)
    if (k->kind == Kind::kString && k->text == key) return v.get();
  return nullptr;
}

// A pickle's strings are whatever bytes the file holds; JSON's must be UTF-8. The bytes are not
// quoted: an error message is text too (a Python exception decodes it as UTF-8).
void require_utf8(const std::string& text, const char* what, const std::string& source) {
  if (!valid_utf8(text))
    throw FormatError(source + ": the stored configuration " + what + " of " + std::to_string(text.size()) +
                      " bytes that is not UTF-8");
}

// A configuration the trainer stored as a dict rather than a JSON string. Depth is bounded: a
// LaserNet configuration nests four levels, and a hostile one must not recurse without end.
nlohmann::json to_json(const PickleValue& v, const std::string& source, int depth = 0) {
  constexpr int kMaxDepth = 32;
  if (depth > kMaxDepth)
    throw FormatError(source + ": the stored configuration nests deeper than " + std::to_string(kMaxDepth) + " levels");
  switch (v.kind) {
    case Kind::kNone:
      return nullptr;
    case Kind::kBool:
      return v.boolean;
    case Kind::kInt:
      return v.integer;
    case Kind::kFloat:
      return v.real;
    case Kind::kString:
      require_utf8(v.text, "holds a string", source);
      return v.text;
    case Kind::kTuple:
    case Kind::kList: {
      nlohmann::json array = nlohmann::json::array();
      for (const PicklePtr& item : v.items) array.push_back(to_json(*item, source, depth + 1));
      return array;
    }
    case Kind::kDict: {
      nlohmann::json object = nlohmann::json::object();
      for (const auto& [key, value] : v.entries) {
        if (key->kind != Kind::kString)
          throw FormatError(source + ": the stored configuration has a " + std::string(kind_name(key->kind)) +
                            " key; a configuration's keys are strings");
        require_utf8(key->text, "has a key", source);
        object[key->text] = to_json(*value, source, depth + 1);
      }
      return object;
    }
    default:
      throw FormatError(source + ": the stored configuration holds a " + std::string(kind_name(v.kind)) +
                        ", which no configuration field takes");
  }
}

std::string top_level_keys(const PickleValue& dict) {
  std::string keys;
  for (const auto& [k, v] : dict.entries)
    if (k->kind == Kind::kString) keys += (keys.empty() ? "'" : ", '") + k->text + "'";
  return keys.empty() ? "none" : keys;
}

const PickleValue* find_state_dict(const PickleValue& root, const CheckpointOptions& options,
                                   const std::string& source) {
  if (!options.state_dict_key.empty()) {
    const PickleValue* state = dict_get(root, options.state_dict_key);
    if (state == nullptr)
      throw FormatError(source + ": has no top-level entry '" + options.state_dict_key +
                        "' (--state-dict-key); its entries are " + top_level_keys(root));
    if (state->kind != Kind::kDict)
      throw FormatError(source + ": entry '" + options.state_dict_key + "' is a " + kind_name(state->kind) +
                        ", not a state dict");
    return state;
  }
  for (const char* key : kStateDictKeys) {
    const PickleValue* nested = dict_get(root, key);
    if (nested != nullptr && nested->kind == Kind::kDict) return nested;
  }
  return &root;
}

}  // namespace

Checkpoint read_torch_checkpoint(const std::uint8_t* bytes, std::size_t size, const std::string& source,
                                 const CheckpointOptions& options) {
  const ZipArchive zip(bytes, size, source);
  const ZipArchive::Entry* pickle = nullptr;
  for (const ZipArchive::Entry& e : zip.entries()) {
    const std::string suffix = "/data.pkl";
    if (e.name.size() > suffix.size() && e.name.compare(e.name.size() - suffix.size(), suffix.size(), suffix) == 0 &&
        e.name.find('/') == e.name.size() - suffix.size()) {
      pickle = &e;
      break;
    }
  }
  if (pickle == nullptr) throw FormatError(source + ": zip archive has no <archive>/data.pkl: not a torch.save file");
  const std::string prefix = pickle->name.substr(0, pickle->name.size() - 9);
  if (const ZipArchive::Entry* order = zip.find(prefix + "/byteorder")) {
    const std::string value(reinterpret_cast<const char*>(zip.data(*order)), order->size);
    if (value != "little")
      throw FormatError(source + ": tensors were saved " + value + "-endian; only little is supported");
  }
  const PicklePtr root = read_pickle(zip.data(*pickle), pickle->size, source + " (" + pickle->name + ")");
  if (root->kind != Kind::kDict)
    throw FormatError(source + ": the checkpoint holds a " + std::string(kind_name(root->kind)) + ", expected a dict");

  Checkpoint checkpoint;
  checkpoint.format = "torch";
  const PickleValue* state = find_state_dict(*root, options, source);
  if (state != root.get()) {
    const PickleValue* config = dict_get(*root, "config");
    if (config != nullptr && config->kind == Kind::kString) checkpoint.config_json = config->text;
    if (config != nullptr && config->kind == Kind::kDict) checkpoint.config_json = to_json(*config, source).dump();
  }
  for (const auto& [key, value] : state->entries) {
    if (key->kind != Kind::kString)
      throw FormatError(source + ": a state-dict key is a " + std::string(kind_name(key->kind)) +
                        ", expected a string");
    if (value->kind == Kind::kTensor)
      checkpoint.tensors.push_back(materialize(key->text, value->tensor, zip, prefix, source));
    else
      checkpoint.non_tensor_entries.push_back(key->text);
  }
  return checkpoint;
}

Checkpoint read_safetensors(const std::uint8_t* bytes, std::size_t size, const std::string& source) {
  if (size < 8) throw FormatError(source + ": too short for a safetensors header length");
  std::uint64_t header_length;
  std::memcpy(&header_length, bytes, 8);
  if (header_length > size - 8)
    throw FormatError(source + ": safetensors header length " + std::to_string(header_length) + " exceeds the file (" +
                      std::to_string(size) + " bytes, truncated?)");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes + 8, bytes + 8 + header_length);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(source + ": safetensors header is not valid JSON: " + e.what());
  }
  if (!header.is_object()) throw FormatError(source + ": safetensors header is not a JSON object");
  const std::uint8_t* data = bytes + 8 + header_length;
  const std::uint64_t data_size = size - 8 - header_length;
  Checkpoint checkpoint;
  checkpoint.format = "safetensors";
  std::map<std::uint64_t, std::pair<std::uint64_t, std::string>> extents;  // begin -> (end, name)
  for (const auto& [name, info] : header.items()) {
    if (name == "__metadata__") {
      if (info.is_object() && info.contains("lasernet_config") && info["lasernet_config"].is_string())
        checkpoint.config_json = info["lasernet_config"].get<std::string>();
      continue;
    }
    const std::string where = source + ": tensor '" + name + "'";
    if (!info.is_object() || !info.contains("dtype") || !info.contains("shape") || !info.contains("data_offsets"))
      throw FormatError(where + ": header entry needs dtype, shape and data_offsets");
    const DtypeInfo* dtype = dtype_of_safetensors(info["dtype"].is_string() ? info["dtype"].get<std::string>() : "");
    if (dtype == nullptr) throw FormatError(where + ": dtype " + info["dtype"].dump() + " is not supported");
    CheckpointTensor t;
    t.name = name;
    t.dtype = dtype->name;
    t.floating = dtype_is_floating(t.dtype);
    if (!info["shape"].is_array()) throw FormatError(where + ": shape is not an array");
    for (const auto& d : info["shape"]) {
      if (!d.is_number_unsigned()) throw FormatError(where + ": shape " + info["shape"].dump() + " is not integers");
      if (d.get<std::uint64_t>() > static_cast<std::uint64_t>(kMaxElements))
        throw FormatError(where + ": shape " + info["shape"].dump() + " is impossible");
      t.shape.push_back(d.get<std::int64_t>());
    }
    std::int64_t count = 0;
    if (!checked_count(t.shape, count)) throw FormatError(where + ": shape " + info["shape"].dump() + " is impossible");
    const auto& offsets = info["data_offsets"];
    if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
        !offsets[1].is_number_unsigned())
      throw FormatError(where + ": data_offsets must be two non-negative integers");
    const auto begin = offsets[0].get<std::uint64_t>(), end = offsets[1].get<std::uint64_t>();
    if (begin > end || end > data_size)
      throw FormatError(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                        "] fall outside the " + std::to_string(data_size) + " data bytes (truncated?)");
    const std::uint64_t need = static_cast<std::uint64_t>(count) * dtype_bytes(t.dtype);
    if (end - begin != need)
      throw FormatError(where + ": holds " + std::to_string(end - begin) + " bytes, shape " + info["shape"].dump() +
                        " of " + t.dtype + " needs " + std::to_string(need));
    if (begin != end) {
      // Two tensors over the same bytes are a forged or corrupt header: the format gives each its own.
      const auto next = extents.lower_bound(begin);
      const auto overlapping = next != extents.end() && next->first < end                         ? next
                               : next != extents.begin() && std::prev(next)->second.first > begin ? std::prev(next)
                                                                                                  : extents.end();
      if (overlapping != extents.end())
        throw FormatError(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                          "] overlap tensor '" + overlapping->second.second + "' at [" +
                          std::to_string(overlapping->first) + ", " + std::to_string(overlapping->second.first) + "]");
      extents.emplace(begin, std::make_pair(end, name));
    }
    if (t.floating) {
      std::vector<std::int64_t> stride(t.shape.size(), 1);
      for (std::size_t d = t.shape.size(); d-- > 1;) stride[d - 1] = stride[d] * t.shape[d];
      decode_strided(data + begin, t.dtype, 0, t.shape, stride, t.values);
    }
    checkpoint.tensors.push_back(std::move(t));
  }
  return checkpoint;
}

Checkpoint read_checkpoint(const std::string& path, const CheckpointOptions& options) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path);
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), "PK\x03\x04", 4) == 0)
    return read_torch_checkpoint(bytes.data(), bytes.size(), path, options);
  if (!bytes.empty() && bytes[0] == 0x80)
    throw FormatError(path +
                      ": a bare pickle (torch.save's pre-1.6 format); re-save it with torch >= 1.6, whose "
                      "default is the zip format");
  if (bytes.size() >= 9 && bytes[8] == '{') return read_safetensors(bytes.data(), bytes.size(), path);
  throw FormatError(path + ": neither a torch.save zip archive nor a safetensors file");
}

}  // namespace lasernet::convert
