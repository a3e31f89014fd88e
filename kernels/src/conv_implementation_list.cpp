// Every convolution implementation, best first, as oneDNN's cpu_convolution_list.cpp holds its
// own: the engine takes, per layer and activation type, the first whose CPU features are active
// and that applies (choose_conv_implementation). An entry is the descriptor its variant's file
// exports, named as that file is; LASERNET_X64 and LASERNET_AARCH64 keep it to the architecture
// its file is compiled for, as oneDNN's CPU_INSTANCE_X64 and CPU_INSTANCE_AARCH64 do. A new
// variant is its file, one line here and one in kernels/CMakeLists.txt.

#include <vector>

#include "lasernet/kernels/conv_implementations.h"

// The lambda's block-scope declaration names the descriptor in lasernet::kernels, so an entry
// needs no declaration elsewhere.
#define LASERNET_ENTRY(variant)              \
  [] {                                       \
    extern const ConvImplementation variant; \
    return variant;                          \
  }(),
#if defined(__aarch64__)
#define LASERNET_X64(variant)
#define LASERNET_AARCH64(variant) LASERNET_ENTRY(variant)
#else
#define LASERNET_X64(variant) LASERNET_ENTRY(variant)
#define LASERNET_AARCH64(variant)
#endif
#define LASERNET_ANY(variant) LASERNET_ENTRY(variant)

namespace lasernet::kernels {

const std::vector<ConvImplementation>& conv_implementations() {
  // Built on first use, after every descriptor is initialized.
  static const std::vector<ConvImplementation> list = {
      // clang-format off
      // Every core with I8MM has DotProd, so withholding dotprod withholds both int8 tiles.
      LASERNET_AARCH64(brgemm_u8s8_4x24_neon_i8mm)
      LASERNET_AARCH64(brgemm_u8s8_4x16_neon_dotprod)
      LASERNET_AARCH64(brgemm_bf16_4x24_neon_bf16)
      // Winograd first: it applies only where its cost model expects it to be faster (LASERNET_CONV
      // forces either choice).
      LASERNET_AARCH64(winograd_f32_4x4_neon)
      LASERNET_AARCH64(brgemm_f32_5x16_neon)
      LASERNET_X64(brgemm_u8s8_6x64_avx512_vnni)
      LASERNET_X64(brgemm_bf16_6x64_avx512_bf16)
      LASERNET_X64(winograd_f32_4x4_avx512)
      LASERNET_X64(brgemm_f32_6x64_avx512)
      LASERNET_X64(winograd_f32_4x4_avx2)
      LASERNET_X64(brgemm_f32_3x32_avx2)
      LASERNET_ANY(im2col_gemm_f32_nchw)
      LASERNET_ANY(reference_f32_nhwc)
      // clang-format on
  };
  return list;
}

}  // namespace lasernet::kernels
