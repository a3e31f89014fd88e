// The batch-reduce GEMM convolution of one ISA over NHWC activations, the way oneDNN's brgconv runs
// LaserNet. CMake compiles this file once per ISA (kernels/CMakeLists.txt) with that ISA's flags.
//
// An output tile is Rows pixels of one output row x Vecs vectors of output channels, held in
// registers through the whole reduction: over the kernel taps that fall inside the input, and over
// the input channels of each. The rows of a tap's A are the input itself (its pixels are
// input_stride floats apart, or stride_w of them for a strided convolution), so nothing is copied;
// B is the tap's weights, packed once. The accumulators start at the bias; residual and ReLU are
// applied before the one store.
// A transposed convolution is the same reduction per output phase (output pixels x with the same
// x mod stride), whose taps read input pixels one apart.

#include <cstdint>

#include "brgemm_conv.h"
#include "brgemm_driver.h"
#include "brgemm_f32_tile.h"
#include "conv/conv_variant.h"

namespace lasernet::kernels::detail::LASERNET_GEMM_ISA {
namespace {

// This ISA's descriptor: its name (the tile's widest shape) and the features it needs.
#if defined(LASERNET_GEMM_AVX512)
#define LASERNET_BRGEMM_F32_VARIANT brgemm_f32_6x64_avx512
#define LASERNET_BRGEMM_F32_FEATURES kAvx512Features
#elif defined(LASERNET_GEMM_AVX2)
#define LASERNET_BRGEMM_F32_VARIANT brgemm_f32_3x32_avx2
#define LASERNET_BRGEMM_F32_FEATURES kAvx2Features
#elif defined(LASERNET_GEMM_NEON)
#define LASERNET_BRGEMM_F32_VARIANT brgemm_f32_5x16_neon
#define LASERNET_BRGEMM_F32_FEATURES kNeonFeatures
#endif

struct Kernel {
  using Input = float;
  static constexpr int kRows = LASERNET_GEMM_ISA::kRows;
  static constexpr int kVecs = LASERNET_GEMM_ISA::kVecs;
  static constexpr Index kLanes = LASERNET_GEMM_ISA::kLanes;
  static constexpr Index kBlock = kLanes * kVecs;
  static constexpr int kChannelParameters = 1;
  static constexpr int kTapExtraRows = 0;
  static Index units(Index channels) { return channels; }
  static bool merges_columns(Index) { return true; }
  static int rows(int vecs) { return rows_for(vecs); }
  // fp32 in, fp32 out: the implementation list offers nothing else.
  static TileFunction tile(int vecs, int rows, DType) { return tile_functions[vecs - 1][rows - 1]; }
};

}  // namespace

std::size_t brgemm_packed_floats(const BrgemmConvProblem& p) {
  return static_cast<std::size_t>(brgemm::PackedLayout<Kernel>{p}.packed_units());
}

void brgemm_pack(const BrgemmConvProblem& p, const float* weight, const float* bias, float* packed) {
  brgemm::pack<Kernel>(p, weight, bias, packed, [](float* row, Index n, Index, float w) { row[n] = w; });
}

void brgemm_conv(const BrgemmConvProblem& p, const BrgemmConvArgs& args, int threads) {
  brgemm::run<Kernel>(p, args, threads);
}

}  // namespace lasernet::kernels::detail::LASERNET_GEMM_ISA

LASERNET_BRGEMM_VARIANT(LASERNET_BRGEMM_F32_VARIANT, DType::kF32, LASERNET_BRGEMM_F32_FEATURES, LASERNET_GEMM_ISA)
