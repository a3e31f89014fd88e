#pragma once

#include <vector>

#include "graph.h"
#include "lasernet/model_io/weight_file.h"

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
// reads. A convolution that reads the graph's input takes fp32 whatever `activations` is (the raw
// range image loses too much in bf16). A convolution writes its implementation's activation type,
// except the one that produces the graph's output, which writes fp32. Returns how many it planned.
int plan_convolutions(Graph& graph, kernels::DType activations, const kernels::Layout* layout);

// Per value, whether it is never negative: a ReLU's output (fused or not), or a crop or a
// concatenation of such values.
std::vector<bool> never_negative_values(const Graph& graph);

// The int8 plan. A convolution whose input is never negative (what a ReLU produced, or a
// concatenation or crop of such) takes the first usable u8 implementation of `layout` (any when
// null); the others (the first layer's, over the raw range image) and the one producing the graph's
// output (the head, reading its u8 input dequantized) take fp32. An int8 convolution reads its
// input and residual with those values' recorded scales and writes u8 after a ReLU, s8 otherwise,
// with its own recorded scale. The scale of a convolution's or concatenation's value is the record
// of its name in `scales`; a crop's is its source's. Throws std::invalid_argument naming the value whose record is
// missing, of the wrong type, or naming no value. Returns how many convolutions it planned in int8.
int plan_int8_convolutions(Graph& graph, const std::vector<model_io::ActivationScale>& scales,
                           const kernels::Layout* layout);

// Gives every value a layout and an element type: a convolution's are its implementation's
// layout and the type plan_convolutions chose, the input's NCHW fp32, a crop's or a
// concatenation's those of its first input, and an add's, a ReLU's or a batch norm's its first
// input's layout and fp32 (their kernels are fp32). A reorder is inserted wherever a reader needs
// another layout or type than its input has (a convolution's input and residual, an fp32 node's
// inputs, a concatenation's later inputs) and before the output, which is NCHW fp32; one reorder
// serves every reader of a value. A u8 or s8 value carries its scale: a reorder that quantizes
// takes the scale its reader expects (a concatenation's, its first input's), and one is also
// inserted where a quantized value's scale differs from that. Returns how many it inserted.
int assign_layouts(Graph& graph);

}  // namespace lasernet::engine
