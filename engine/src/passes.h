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

// Chooses each convolution's implementation, the first of kernels::conv_implementations() that the
// CPU and ISA limit allow, that applies, that computes in `activations` and that is of `layout`
// (any layout when null), and packs its weights and bias once, in the layout that implementation
// reads. A convolution writes its implementation's activation type, except the one that produces
// the graph's output, which writes fp32. Returns how many it planned.
int plan_convolutions(Graph& graph, kernels::DType activations, const kernels::Layout* layout);

// Gives every value a layout and an element type: a convolution's are its implementation's
// layout and the type plan_convolutions chose, the input's NCHW fp32, a crop's or a
// concatenation's those of its first input, and an add's, a ReLU's or a batch norm's its first
// input's layout and fp32 (their kernels are fp32). A reorder is inserted wherever a reader needs
// another layout or type than its input has (a convolution's input and residual, an fp32 node's
// inputs, a concatenation's later inputs) and before the output, which is NCHW fp32; one reorder
// serves every reader of a value. Returns how many it inserted.
int assign_layouts(Graph& graph);

}  // namespace lasernet::engine
