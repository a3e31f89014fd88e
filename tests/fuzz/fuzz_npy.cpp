#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    lasernet::model_io::parse_npy(data, size, "fuzz");
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
