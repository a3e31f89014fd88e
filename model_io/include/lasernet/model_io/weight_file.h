#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "lasernet/model_io/model_config.h"

namespace lasernet::model_io {

// The .lnw weight file (docs/weight-format.md): a 64-byte header, the model configuration as JSON,
// a tensor table, the tensor names, then each tensor's float32 data 64-byte aligned, so a mapped
// file's tensors are used in place.
inline constexpr char kWeightMagic[8] = {'L', 'N', 'W', 'E', 'I', 'G', 'H', 'T'};
// Version 2 adds activation scale records (int8 calibration); a file without any is written as
// version 1, byte for byte what version 1 writers wrote. The reader takes both.
inline constexpr std::uint32_t kWeightFormatVersion = 2;
inline constexpr std::uint32_t kEndianMarker = 0x0A0B0C0Du;
inline constexpr std::uint32_t kDtypeFloat32 = 1;
// Table entries of version 2 that are not parameters: the float32 scales of one activation
// quantized to u8 or to s8, one per channel or one for all, named by the engine's name for the
// value (docs/weight-format.md).
inline constexpr std::uint32_t kDtypeActivationScaleU8 = 3;
inline constexpr std::uint32_t kDtypeActivationScaleS8 = 4;
inline constexpr std::size_t kHeaderBytes = 64;
inline constexpr std::size_t kTableEntryBytes = 80;
inline constexpr std::size_t kTensorAlignment = 64;
inline constexpr std::size_t kMaxRank = 4;

struct TensorView {
  std::string name;
  std::vector<std::int64_t> shape;
  const float* data = nullptr;
  std::int64_t numel() const;
};

struct TensorToWrite {
  std::string name;
  std::vector<std::int64_t> shape;
  const float* data = nullptr;
};

// What one unit of a quantized activation is worth, as int8 calibration chose it: the activation
// is the engine's value `value` (a name describe_steps shows), held as u8 (it is never negative)
// or s8, with one scale per channel or a single one for every channel.
enum class QuantizedType { kU8, kS8 };
struct ActivationScale {
  std::string value;
  QuantizedType type = QuantizedType::kU8;
  std::vector<float> scales;
};
const char* quantized_type_name(QuantizedType type);  // "u8", "s8"

// Validates the configuration and every tensor against the shapes it implies (missing, unexpected,
// duplicate or misshapen tensors throw FormatError), and every scale (finite, positive, named once),
// then lays the file out: version 1 without scales, version 2 with.
std::vector<std::uint8_t> serialize_weight_file(const std::string& config_json,
                                                const std::vector<TensorToWrite>& tensors,
                                                const std::vector<ActivationScale>& scales = {});
// Writes through a temporary file and a rename, so a reader never sees half a file.
void write_weight_file(const std::string& path, const std::string& config_json,
                       const std::vector<TensorToWrite>& tensors, const std::vector<ActivationScale>& scales = {});

class WeightFile {
 public:
  // Memory-maps the file read-only. Everything is checked before the object exists: magic, version,
  // endianness, every offset and size against the file length (overflow-safe), alignment,
  // checksums, and each tensor's shape against the configuration. Throws FormatError.
  static WeightFile open(const std::string& path);
  // The same checks on bytes already in memory (copied to 64-byte aligned storage).
  static WeightFile from_bytes(const std::uint8_t* bytes, std::size_t size, const std::string& source);

  const ModelConfig& config() const { return config_; }
  const std::vector<TensorView>& tensors() const { return tensors_; }
  // The activation scale records, in file order (none in a version 1 file).
  const std::vector<ActivationScale>& activation_scales() const { return scales_; }
  // Throws FormatError naming the tensor when it is absent.
  const TensorView& tensor(const std::string& name) const;
  std::size_t size_bytes() const { return size_; }
  const std::string& source() const { return source_; }

 private:
  class Storage;
  WeightFile(std::shared_ptr<const Storage> storage, const std::string& source);

  std::shared_ptr<const Storage> storage_;
  std::string source_;
  std::size_t size_ = 0;
  ModelConfig config_;
  std::vector<TensorView> tensors_;
  std::vector<ActivationScale> scales_;
  std::unordered_map<std::string, std::size_t> index_;
};

// The parameter tensors of `file` as a writer takes them, pointing into its mapping (which must
// outlive them): what rewriting a model with other activation scales starts from.
std::vector<TensorToWrite> tensors_to_write(const WeightFile& file);

}  // namespace lasernet::model_io
