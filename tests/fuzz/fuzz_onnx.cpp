// The ONNX importer on arbitrary bytes: a FormatError or a graph that passes the configuration's own
// graph checks, nothing else. External data is refused here (no folder), as for any in-memory model.
#include "lasernet/convert/onnx_import.h"
#include "lasernet/model_io/format_error.h"

extern "C" int LLVMFuzzerTestOneInput(const unsigned char* data, unsigned long size) {
  try {
    const lasernet::convert::OnnxImport model = lasernet::convert::import_onnx(data, size, "fuzz", "");
    lasernet::model_io::check_graph(model.graph, model.input_channels, "fuzz");
    volatile std::size_t sink = lasernet::model_io::graph_section_json(model.graph).size();
    for (const auto& p : model.parameters) sink = sink + p.values.size();
  } catch (const lasernet::model_io::FormatError&) {
  }
  return 0;
}
