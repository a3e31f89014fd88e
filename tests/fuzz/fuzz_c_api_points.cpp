// The C API's point input with fuzzed count, stride and field offsets (issue 17: offsets whose sums
// wrapped used to pass the check and read outside the caller's buffer). The struct carries no
// buffer length, so the caller guarantees count * stride readable bytes; this target keeps that
// promise whenever the layout is one the library must accept, and otherwise hands it a 16-byte
// buffer that any read past would overrun (ASan), checking the status against an independent
// 128-bit evaluation of the rules in lasernet.h.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "lasernet/lasernet.h"
#include "lasernet/model_io/model_config.h"
#include "lasernet/model_io/network_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace {

constexpr std::size_t kMaxPoints = 4096;
constexpr unsigned __int128 kLargestBufferMade = 1 << 20;

lasernet_detector* make_detector() {
  const std::string config = R"({"input": {"channels": 5, "height": 8, "width": 32},
    "modules": {"1a": {"width": 2, "blocks": 1}, "2a": {"width": 2, "blocks": 1}, "3a": {"width": 2, "blocks": 1},
                "1b": {"width": 2, "blocks": 1}, "2b": {"width": 2, "blocks": 1}, "1c": {"width": 2, "blocks": 1}},
    "downsample_stride": [1, 2], "upsample_kernel": [1, 4],
    "head": {"classes": ["vehicle"], "components": [1]}})";
  const auto params = lasernet::model_io::expected_parameters(
      lasernet::model_io::graph_spec(lasernet::model_io::parse_model_config(config, "fuzz config")));
  std::vector<std::vector<float>> storage;
  std::vector<lasernet::model_io::TensorToWrite> tensors;
  storage.reserve(params.size());
  for (const auto& p : params) {
    std::int64_t n = 1;
    for (std::int64_t d : p.shape) n *= d;
    storage.emplace_back(static_cast<std::size_t>(n), 0.1f);
    tensors.push_back({p.name, p.shape, storage.back().data()});
  }
  const auto bytes = lasernet::model_io::serialize_weight_file(config, tensors);
  lasernet_options options;
  lasernet_default_options(&options);
  options.max_points = kMaxPoints;
  lasernet_detector* detector = nullptr;
  if (lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &detector) != LASERNET_OK)
    std::abort();
  return detector;
}

std::uint64_t take(const unsigned char*& data, unsigned long& size) {
  std::uint64_t v = 0;
  const unsigned long n = size < 8 ? size : 8;
  std::memcpy(&v, data, n);
  data += n;
  size -= n;
  return v;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  static lasernet_detector* detector = make_detector();
  lasernet_point_cloud cloud{};
  // Small counts most of the time, so accepted layouts are reached and run through the detector.
  const std::uint64_t raw_count = take(data, size);
  cloud.count = (raw_count & 1) ? raw_count >> 1 : (raw_count >> 1) % (kMaxPoints + 8);
  cloud.stride = take(data, size);
  std::size_t* offsets[4] = {&cloud.x_offset, &cloud.y_offset, &cloud.z_offset, &cloud.intensity_offset};
  for (std::size_t* o : offsets) *o = take(data, size);

  bool offsets_fit = true;
  for (std::size_t* o : offsets) offsets_fit = offsets_fit && static_cast<unsigned __int128>(*o) + 4 <= cloud.stride;
  const unsigned __int128 span = static_cast<unsigned __int128>(cloud.count) * cloud.stride;
  const bool too_many = cloud.count > kMaxPoints;
  const bool must_refuse = cloud.count > 0 && (!offsets_fit || span > PTRDIFF_MAX);

  std::vector<unsigned char> buffer;
  if (!too_many && !must_refuse) {
    if (span > kLargestBufferMade) return 0;  // a valid layout larger than this target allocates
    buffer.resize(static_cast<std::size_t>(span));
    for (std::size_t i = 0; i < buffer.size(); ++i) buffer[i] = size ? data[i % size] : 0;
  } else {
    buffer.resize(16);
  }
  cloud.data = buffer.data();
  const lasernet_status status = lasernet_detect(detector, &cloud);
  const lasernet_status expected = too_many      ? LASERNET_ERROR_TOO_MANY_POINTS
                                   : must_refuse ? LASERNET_ERROR_INVALID_ARGUMENT
                                                 : LASERNET_OK;
  if (status != expected) std::abort();
  return 0;
}
