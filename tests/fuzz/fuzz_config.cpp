// The model configuration as the detector reads it (the network's sections, then projection and
// postprocess). Any exception other than FormatError, e.g. a JSON type error from a field read
// without its type checked, is a defect and ends the run.
#include <string>

#include "lasernet/detector/detector_config.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    lasernet::detector::parse_detector_config(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
