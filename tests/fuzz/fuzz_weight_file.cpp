// The .lnw reader on arbitrary bytes: a FormatError or a valid file, nothing else.
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/weight_file.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    const auto file = lasernet::model_io::WeightFile::from_bytes(data, size, "fuzz");
    volatile float sink = 0;
    for (const auto& t : file.tensors())
      if (t.numel() > 0) sink = sink + t.data[t.numel() - 1];
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
