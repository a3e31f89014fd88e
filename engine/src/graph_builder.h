#pragma once

#include "graph.h"
#include "lasernet/model_io/graph_spec.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::engine {

// The unfused graph of the network: every convolution, batch norm, ReLU, add, crop and concat as
// its own node, with weights pointing into the (validated) weight file. The same for a configured
// LaserNet and an imported graph, so every pass applies to both.
Graph build_graph(const model_io::GraphSpec& spec, const model_io::WeightFile& weights);

}  // namespace lasernet::engine
