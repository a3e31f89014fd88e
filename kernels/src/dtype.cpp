#include "lasernet/kernels/dtype.h"

namespace lasernet::kernels {

const DTypeTraits& dtype_traits(DType dtype) {
  static const DTypeTraits table[] = {{"f32", sizeof(float)}, {"bf16", sizeof(Bf16)}};
  return table[static_cast<int>(dtype)];
}

}  // namespace lasernet::kernels
