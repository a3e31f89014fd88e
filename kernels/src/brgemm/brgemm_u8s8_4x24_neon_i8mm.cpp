// The batch-reduce GEMM convolution over u8 NHWC activations with AArch64's FEAT_I8MM: USMMLA,
// u8 activations by s8 weights, 2 pixels x 8 channels against 2 output channels x 8 channels per
// instruction (neon_mmla_tile.h has the tile). Unlike SDOT (brgemm_u8s8_4x16_neon_dotprod.cpp) it
// takes the u8 activations as they are: nothing is flipped and no weight sums are packed. CMake
// compiles this file with +i8mm; the implementation list runs it only where the CPU reports i8mm.
//
// The reduction is exact (integers), so the only roundings are the epilogue's
// (neon_int8_epilogue.h), bit for bit those of the reference twin.

#include <arm_neon.h>

#include <cstdint>

#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "conv/conv_variant.h"
#include "neon_int8_epilogue.h"
#include "neon_mmla_tile.h"

namespace lasernet::kernels::detail::neon_i8mm {
namespace {

using brgemm::Index;
using neon_int8::Output;

struct Int8Ops {
  using Input = std::uint8_t;
  using Accumulator = int32x4_t;
  using Output = neon_int8::Output;
  static constexpr Index kGroup = 8;
  static constexpr int kOutputs = 3;
  static constexpr int kChannelParameters = 4;
  static constexpr Index output_bytes(Output out) { return neon_int8::output_bytes(out); }
  static Output output_of(DType d) {
    return d == DType::kU8 ? Output::kU8 : d == DType::kS8 ? Output::kS8 : Output::kF32;
  }
  static int32x4_t zero() { return vdupq_n_s32(0); }
  static int32x4_t mmla(int32x4_t acc, uint8x16_t pixels, uint8x16_t weights) {
    return vusmmlaq_s32(acc, pixels, vreinterpretq_s8_u8(weights));
  }
  // Channels 0 .. 3 of pixel `half` of a pair from the accumulators of channel pairs (0, 1) and (2, 3).
  static int32x4_t pixel(int32x4_t pair01, int32x4_t pair23, int half) {
    const int64x2_t x = vreinterpretq_s64_s32(pair01), y = vreinterpretq_s64_s32(pair23);
    return vreinterpretq_s32_s64(half == 0 ? vzip1q_s64(x, y) : vzip2q_s64(x, y));
  }
  template <int Vecs, Output Out>
  static void store(const int32x4_t (&exact)[Vecs], char* out, const std::uint8_t* res,
                    const brgemm::TileEpilogue<std::uint8_t>& e) {
    neon_int8::store_pixel<Vecs, Out>(exact, out, res, e);
  }
  // An integer in [-127, 127] held as a float, as s8.
  static void store_weight(char* at, float w) { *at = static_cast<char>(static_cast<std::int8_t>(w)); }
};

using Kernel = mmla::Kernel<Int8Ops>;

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, const float* channel_scale,
                 const float* residual_scale, const float* output_scale, float* packed) {
  mmla::pack<Int8Ops>(p, weight, bias, packed);
  brgemm::pack_int8_scales<Kernel>(p, channel_scale, residual_scale, output_scale, packed);
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::neon_i8mm

LASERNET_BRGEMM_VARIANT(brgemm_u8s8_4x24_neon_i8mm, DType::kU8, kNeonFeatures | kFeatureDotProd | kFeatureI8mm,
                        neon_i8mm)
