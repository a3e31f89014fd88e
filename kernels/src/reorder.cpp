#include "lasernet/kernels/reorder.h"

#include <algorithm>

#include "parallel.h"
#include "require.h"

namespace lasernet::kernels {
namespace {

using Index = std::int64_t;

inline float load(const float* p) { return *p; }
inline float load(const Bf16* p) { return bf16_to_float(*p); }
inline void store(float* p, float v) { *p = v; }
inline void store(Bf16* p, float v) { *p = float_to_bf16(v); }

// The element offset of (c, y, x) in a view is at(c, y) + x * x_step().
struct Indexer {
  bool nhwc;
  Index stride, plane, width;
  Index at(Index c, Index y) const { return nhwc ? y * width * stride + c : c * plane + y * width; }
  Index x_step() const { return nhwc ? stride : 1; }
};

// Pixels per block of a row written plane by plane: the block's NHWC source (kColumnBlock pixels
// of all channels, 11 KiB for the 44-channel head) stays in L1 while every plane takes its run of
// it; walking a whole row per plane instead re-read the row from L2 once per channel.
constexpr Index kColumnBlock = 64;

template <typename Src, typename Dst>
void reorder_typed(const Src* src, const Indexer& from, Dst* dst, const Indexer& to, Index channels, Index height,
                   Index width, int num_threads) {
  // Rows in parallel; within a row, the loop order walks the destination contiguously.
  const Index from_step = from.x_step(), to_step = to.x_step();
  detail::parallel_for(num_threads, height, [&](Index y) {
    if (to.nhwc) {
      for (Index x = 0; x < width; ++x)
        for (Index c = 0; c < channels; ++c)
          store(dst + to.at(c, y) + x * to_step, load(src + from.at(c, y) + x * from_step));
      return;
    }
    for (Index x0 = 0; x0 < width; x0 += kColumnBlock) {
      const Index n = std::min(width, x0 + kColumnBlock) - x0;
      for (Index c = 0; c < channels; ++c) {
        const Src* in = src + from.at(c, y) + x0 * from_step;
        Dst* out = dst + to.at(c, y) + x0;
        for (Index x = 0; x < n; ++x) store(out + x, load(in + x * from_step));
      }
    }
  });
}

template <typename Src>
void reorder_from(const Src* src, const Indexer& from, void* dst, DType dst_type, const Indexer& to, Index channels,
                  Index height, Index width, int num_threads) {
  if (dst_type == DType::kBf16) {
    reorder_typed(src, from, static_cast<Bf16*>(dst), to, channels, height, width, num_threads);
  } else {
    reorder_typed(src, from, static_cast<float*>(dst), to, channels, height, width, num_threads);
  }
}

Indexer indexer_of(const ActivationView& view, Index channels, Index height, Index width) {
  const bool nhwc = view.layout == Layout::kNhwc;
  detail::require(!nhwc || view.pixel_stride >= channels, "reorder", [&] {
    return "NHWC pixel stride " + std::to_string(view.pixel_stride) + " smaller than the channels (" +
           std::to_string(channels) + ")";
  });
  return {nhwc, view.pixel_stride, height * width, width};
}

}  // namespace

void reorder(const void* src, const ActivationView& src_view, void* dst, const ActivationView& dst_view,
             std::int64_t channels, std::int64_t height, std::int64_t width, int num_threads) {
  const Indexer from = indexer_of(src_view, channels, height, width);
  const Indexer to = indexer_of(dst_view, channels, height, width);
  if (src_view.dtype == DType::kBf16) {
    reorder_from(static_cast<const Bf16*>(src), from, dst, dst_view.dtype, to, channels, height, width, num_threads);
  } else {
    reorder_from(static_cast<const float*>(src), from, dst, dst_view.dtype, to, channels, height, width, num_threads);
  }
}

}  // namespace lasernet::kernels
