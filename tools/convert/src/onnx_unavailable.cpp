// The ONNX route in a build configured without libonnx-dev: every other route of lasernet-convert,
// and the library, build and run without it.
#include "lasernet/convert/onnx_import.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::convert {
namespace {

[[noreturn]] void refuse(const std::string& source) {
  throw model_io::FormatError(source +
                              ": this lasernet-convert was built without ONNX support; install libonnx-dev and "
                              "libprotobuf-dev (tools/scripts/install-deps.sh) and configure again");
}

}  // namespace

bool onnx_import_available() { return false; }

OnnxImport import_onnx(const std::uint8_t*, std::size_t, const std::string& source, const std::string&) {
  refuse(source);
}

OnnxImport read_onnx(const std::string& path) { refuse(path); }

}  // namespace lasernet::convert
