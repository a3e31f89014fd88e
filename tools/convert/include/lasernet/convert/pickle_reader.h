#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace lasernet::convert {

// What a restricted unpickling of a PyTorch checkpoint can produce. Nothing here is ever called
// or constructed from a name in the file: globals are checked against a fixed list of names and
// interpreted by this reader, so a checkpoint cannot run code.
struct PickleValue;
using PicklePtr = std::shared_ptr<PickleValue>;

struct TensorRecord {
  std::string storage_key;    // the zip entry data/<key>
  std::string storage_dtype;  // "float32", "float64", "float16", "bfloat16", "int64", ...
  std::int64_t storage_numel = 0;
  std::int64_t offset = 0;  // in elements
  std::vector<std::int64_t> shape, stride;
};

struct PickleValue {
  enum class Kind {
    kNone,
    kBool,
    kInt,
    kFloat,
    kString,
    kBytes,
    kTuple,
    kList,
    kDict,
    kGlobal,
    kStorage,
    kTensor,
    kMark,
    kNumpyDtype  // a numeric numpy.dtype, only ever an argument of a numpy scalar; text is its code ("f8")
  };
  Kind kind = Kind::kNone;
  bool boolean = false;
  std::int64_t integer = 0;
  double real = 0.0;
  std::string text;              // string, bytes, "module.name" of a global, or a storage's dtype
  std::vector<PicklePtr> items;  // tuple, list
  std::vector<std::pair<PicklePtr, PicklePtr>> entries;  // dict, in insertion order
  TensorRecord tensor;                                   // tensor; storage uses key, dtype and numel

  PickleValue() = default;
  PickleValue(const PickleValue&) = delete;
  PickleValue& operator=(const PickleValue&) = delete;
  // Frees nested containers with a work list instead of recursion: a hostile pickle can nest
  // tuples a million deep in a few megabytes, and recursive destruction would overflow the stack.
  ~PickleValue();
};

const char* kind_name(PickleValue::Kind kind);

// Runs the pickle program `bytes` (protocols 2 to 5) with only the opcodes and globals a tensor
// state dict needs: collections.OrderedDict, torch._utils._rebuild_tensor_v2 and
// _rebuild_parameter, torch.*Storage types, and persistent ids of the form
// ('storage', type, key, location, numel). One more thing a trainer saves beside its weights is
// read: a numpy scalar of a numeric dtype (a saved metric), numpy.core.multiarray.scalar(dtype,
// bytes), which becomes an int or float; numpy.dtype and _codecs.encode are accepted only to build
// its arguments, and are interpreted here, never called. Anything else throws FormatError naming
// the opcode or global and its offset.
PicklePtr read_pickle(const std::uint8_t* bytes, std::size_t size, const std::string& source);

}  // namespace lasernet::convert
