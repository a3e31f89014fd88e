#include "lasernet/convert/checkpoint.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    lasernet::convert::read_safetensors(data, size, "fuzz");
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
