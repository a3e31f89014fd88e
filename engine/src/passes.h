#pragma once

#include "graph.h"

namespace lasernet::engine {

// A batch norm whose input is a convolution read by nothing else is folded into that convolution's
// weights and bias (computed in double, see kernels::fold_batch_norm). Returns how many were folded.
int fold_batch_norms(Graph& graph);

// conv -> add(conv, x) becomes a conv with x as its residual; conv/transposed conv -> ReLU becomes a
// conv with a fused ReLU. A value read by more than one node is never fused away. Returns how many
// nodes were removed.
int fuse_epilogues(Graph& graph);

}  // namespace lasernet::engine
