// The restricted pickle machine alone, so mutations reach its opcodes without a valid zip around them.
#include "lasernet/convert/pickle_reader.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    lasernet::convert::read_pickle(data, size, "fuzz");
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
