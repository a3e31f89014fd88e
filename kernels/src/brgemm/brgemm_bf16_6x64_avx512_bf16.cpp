// The batch-reduce GEMM convolution over bf16 NHWC activations with AVX512-BF16: vdpbf16ps
// multiplies pairs of bf16 input channels by pairs of bf16 weights and adds both products to fp32
// accumulators. The tile is avx512_dot_tile.h's, the walk over rows, phases and taps
// brgemm_driver.h's; this file has what is bf16 about them. xsimd 8 has no bf16 type, so it is
// written in intrinsics. CMake compiles it with the AVX-512 and AVX512-BF16 flags; the
// implementation list runs it only where avx512_bf16 is active.
//
// A pair of channels (2i, 2i + 1) of one pixel is one 32-bit broadcast, lower half channel 2i, as
// the packed B holds weight pairs: row i of a tap is [out channel][2] bf16. An odd channel count's
// last channel is a pair with a zero upper half (its weights' upper halves are packed as zeros).

#include <immintrin.h>

#include <cstdint>
#include <cstring>

#include "avx512_dot_tile.h"
#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "conv/conv_variant.h"

namespace lasernet::kernels::detail::avx512_bf16 {
namespace {

using avx512_dot::kLanes;
using brgemm::Index;
using brgemm::TileEpilogue;

// The zero-masking forms: GCC 12's unmasked ones trip -Wmaybe-uninitialized inside its own header.
inline __m512 bf16_to_f32(__m256i h) {
  const __mmask16 all = static_cast<__mmask16>(0xffff);
  return _mm512_castsi512_ps(_mm512_maskz_slli_epi32(all, _mm512_maskz_cvtepu16_epi32(all, h), 16));
}

struct Bf16Dot {
  using Input = Bf16;
  using Accumulator = __m512;
  static constexpr Index kGroup = 2;
  static constexpr int kChannelParameters = 1;
  static constexpr DType kNarrowOutput = DType::kBf16;
  static constexpr DType kSignedOutput = DType::kBf16;

  static Accumulator zero() { return _mm512_setzero_ps(); }
  static Accumulator add(Accumulator x, Accumulator y) { return _mm512_add_ps(x, y); }
  static void accumulate(Accumulator& acc, __m512i a, __m512i b) {
    acc = _mm512_dpbf16_ps(acc, (__m512bh)a, (__m512bh)b);
  }
  static __m512 value(Accumulator acc, int v, const TileEpilogue<Bf16>& e) {
    return _mm512_add_ps(acc, _mm512_load_ps(e.bias + v * kLanes));
  }
  static __m512 add_residual(__m512 value, const Bf16* res, __mmask16 mask, bool whole, int,
                             const TileEpilogue<Bf16>&) {
    const __m256i h =
        whole ? _mm256_loadu_si256(reinterpret_cast<const __m256i*>(res)) : _mm256_maskz_loadu_epi16(mask, res);
    return _mm512_add_ps(value, bf16_to_f32(h));
  }
  template <DType Out>
  static void store(__m512 value, char* dst, __mmask16 mask, bool whole, int, const TileEpilogue<Bf16>&) {
    static_assert(Out == DType::kBf16);
    const __m256i h = (__m256i)_mm512_cvtneps_pbh(value);
    if (whole) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), h);
    } else {
      _mm256_mask_storeu_epi16(dst, mask, h);
    }
  }
};

using Kernel = avx512_dot::Kernel<Bf16Dot>;

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  brgemm::pack<Kernel>(p, weight, bias, packed, [](float* row, Index n, Index ci, float w) {
    const Bf16 h = float_to_bf16(w);
    std::memcpy(reinterpret_cast<char*>(row) + (n * 2 + ci % 2) * sizeof(Bf16), &h, sizeof h);
  });
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::avx512_bf16

LASERNET_BRGEMM_VARIANT(brgemm_bf16_6x64_avx512_bf16, DType::kBf16, kAvx512Features | kFeatureAvx512Bf16, avx512_bf16)
