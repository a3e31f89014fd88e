#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels {

const DTypeTraits& dtype_traits(DType dtype) {
  static const DTypeTraits table[] = {{"f32", sizeof(float), false, 0.0f, 0.0f},
                                      {"bf16", sizeof(Bf16), false, 0.0f, 0.0f},
                                      {"u8", 1, true, 0.0f, 255.0f},
                                      {"s8", 1, true, -128.0f, 127.0f}};
  return table[static_cast<int>(dtype)];
}

}  // namespace lasernet::kernels
