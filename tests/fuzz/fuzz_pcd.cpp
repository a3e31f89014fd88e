#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    lasernet::detector::parse_pcd(reinterpret_cast<const char*>(data), size, "fuzz");
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
