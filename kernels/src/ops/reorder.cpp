#include "lasernet/kernels/reorder.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <string>
#include <type_traits>

#include "cpu/parallel.h"
#include "cpu/require.h"

namespace lasernet::kernels {
namespace {

using Index = std::int64_t;

// Element conversions through fp32, of element p of channel c; a quantized type's carry the
// channels' scales.
struct F32 {
  using T = float;
  float load(const float* p, Index) const { return *p; }
  void store(float* p, float v, Index) const { *p = v; }
};
struct BF16 {
  using T = Bf16;
  float load(const Bf16* p, Index) const { return bf16_to_float(*p); }
  void store(Bf16* p, float v, Index) const { *p = float_to_bf16(v); }
};
struct U8 {
  using T = std::uint8_t;
  const float* scales;
  float load(const std::uint8_t* p, Index c) const { return static_cast<float>(*p) * scales[c]; }
  void store(std::uint8_t* p, float v, Index c) const { *p = quantize_u8(v, 1.0f / scales[c]); }
};
struct S8 {
  using T = std::int8_t;
  const float* scales;
  float load(const std::int8_t* p, Index c) const { return static_cast<float>(*p) * scales[c]; }
  void store(std::int8_t* p, float v, Index c) const { *p = quantize_s8(v, 1.0f / scales[c]); }
};

// One pixel's `count` channels of fp32 quantized as kernels::quantize does (clamp, a NaN to the
// lowest, then round to nearest even) with the channels' inverse scales, 16 at a time with SSE2,
// which every x86-64 CPU has: written as plain code, GCC turns the clamps into branches on the
// data and the loop runs at a mispredict per element.
template <typename Out>
void quantize_run(const float* in, Out* out, Index count, const float* inverse_scales) {
  constexpr bool is_unsigned = std::is_same_v<Out, std::uint8_t>;
  constexpr float lowest = is_unsigned ? 0.0f : -128.0f, highest = is_unsigned ? 255.0f : 127.0f;
  Index i = 0;
#if defined(__SSE2__)
  const __m128 lo = _mm_set1_ps(lowest), hi = _mm_set1_ps(highest);
  const auto quarter = [&](Index at) {
    const __m128 x = _mm_mul_ps(_mm_loadu_ps(in + at), _mm_loadu_ps(inverse_scales + at));
    return _mm_cvtps_epi32(_mm_min_ps(_mm_max_ps(x, lo), hi));
  };
  for (; i + 16 <= count; i += 16) {
    const __m128i low = _mm_packs_epi32(quarter(i), quarter(i + 4));
    const __m128i high = _mm_packs_epi32(quarter(i + 8), quarter(i + 12));
    const __m128i bytes = is_unsigned ? _mm_packus_epi16(low, high) : _mm_packs_epi16(low, high);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), bytes);
  }
#endif
  for (; i < count; ++i)
    out[i] = static_cast<Out>(static_cast<std::int32_t>(quantize_clamped(in[i], inverse_scales[i], lowest, highest)));
}

template <typename Src, typename Dst>
constexpr bool kQuantizesF32 = std::is_same_v<Src, F32> && (std::is_same_v<Dst, U8> || std::is_same_v<Dst, S8>);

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
void reorder_typed(const Src& sc, const typename Src::T* src, const Indexer& from, const Dst& dc, typename Dst::T* dst,
                   const Indexer& to, Index channels, Index height, Index width, int num_threads) {
  // Rows in parallel; within a row, the loop order walks the destination contiguously.
  const Index from_step = from.x_step(), to_step = to.x_step();
  // The quantizing path multiplies by inverse scales, computed once as kernels::quantize's
  // callers compute them (at most a slice of 4096 channels: wider tensors take the plain loop).
  constexpr Index kMaxQuantizedChannels = 4096;
  float inverse[kMaxQuantizedChannels];
  bool vector_quantize = false;
  if constexpr (kQuantizesF32<Src, Dst>) {
    vector_quantize = to.nhwc && from.nhwc && channels <= kMaxQuantizedChannels;
    for (Index c = 0; vector_quantize && c < channels; ++c) inverse[c] = 1.0f / dc.scales[c];
  }
  detail::parallel_for(num_threads, height, [&](Index y) {
    if (to.nhwc && from.nhwc) {
      // A type change within NHWC (the quantizing reorders of the int8 plan): each pixel's
      // channels are contiguous on both sides, a loop the compiler vectorizes.
      for (Index x = 0; x < width; ++x) {
        const typename Src::T* in = src + from.at(0, y) + x * from_step;
        typename Dst::T* out = dst + to.at(0, y) + x * to_step;
        if constexpr (kQuantizesF32<Src, Dst>) {
          if (vector_quantize) {
            quantize_run(in, out, channels, inverse);
            continue;
          }
        }
        for (Index c = 0; c < channels; ++c) dc.store(out + c, sc.load(in + c, c), c);
      }
      return;
    }
    if (to.nhwc) {
      for (Index x = 0; x < width; ++x)
        for (Index c = 0; c < channels; ++c)
          dc.store(dst + to.at(c, y) + x * to_step, sc.load(src + from.at(c, y) + x * from_step, c), c);
      return;
    }
    for (Index x0 = 0; x0 < width; x0 += kColumnBlock) {
      const Index n = std::min(width, x0 + kColumnBlock) - x0;
      for (Index c = 0; c < channels; ++c) {
        const typename Src::T* in = src + from.at(c, y) + x0 * from_step;
        typename Dst::T* out = dst + to.at(c, y) + x0;
        for (Index x = 0; x < n; ++x) dc.store(out + x, sc.load(in + x * from_step, c), c);
      }
    }
  });
}

// Calls f with the conversion of `view`'s type.
template <typename F>
void with_conversion(const ActivationView& view, F&& f) {
  switch (view.dtype) {
    case DType::kF32:
      return f(F32{});
    case DType::kBf16:
      return f(BF16{});
    case DType::kU8:
      return f(U8{view.scales});
    case DType::kS8:
      return f(S8{view.scales});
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
  for (const ActivationView* view : {&src_view, &dst_view})
    if (dtype_quantized(view->dtype))
      detail::require_scales(view->scales, channels, "reorder", dtype_name(view->dtype));
  with_conversion(src_view, [&](auto sc) {
    using Src = decltype(sc);
    with_conversion(dst_view, [&](auto dc) {
      using Dst = decltype(dc);
      reorder_typed(sc, static_cast<const typename Src::T*>(src), from, dc, static_cast<typename Dst::T*>(dst), to,
                    channels, height, width, num_threads);
    });
  });
}

}  // namespace lasernet::kernels
