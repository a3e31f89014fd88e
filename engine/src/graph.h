#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "lasernet/kernels/aligned_buffer.h"
#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/kernels/conv_transpose2d.h"
#include "lasernet/kernels/dtype.h"

namespace lasernet::engine {

// The network as a graph of primitive nodes, in topological order. Every node produces one value;
// a value's id is its node's index. Load-time passes rewrite it (fold, fuse) before execution.
// kReorder copies its input into the node's layout and element type (passes.h, assign_layouts).
enum class NodeKind { kInput, kConv, kConvTranspose, kBatchNorm, kRelu, kAdd, kConcat, kCrop, kReorder };

const char* node_kind_name(NodeKind kind);

struct Node {
  NodeKind kind = NodeKind::kInput;
  std::string name;
  std::vector<int> inputs;  // kCrop: the source, then the values it takes an extent from
  bool removed = false;
  // The layout and element type of the value this node produces; the graph's input and output
  // are NCHW fp32.
  kernels::Layout layout = kernels::Layout::kNchw;
  kernels::DType dtype = kernels::DType::kF32;
  const float* scales = nullptr;  // u8, s8: what one unit of each channel is worth (Graph::owned)

  // kConv, kConvTranspose: window of a 1-sample input; in_h, in_w are filled in per input size.
  kernels::ConvTranspose2dShape window;
  const float* weight = nullptr;
  const float* bias = nullptr;  // null: no bias
  int residual = -1;            // fused: a value added before the ReLU
  bool relu = false;            // fused ReLU
  // Chosen once at load (passes.h, plan_convolutions), with the weights and bias it reads; an
  // int8 one with the scales of its input, residual and output, and the residual's type.
  const kernels::ConvImplementation* implementation = nullptr;
  const float* packed = nullptr;
  kernels::ConvQuantization quantization;
  kernels::DType residual_dtype = kernels::DType::kF32;

  // kCrop: what it keeps of the height and of the width, from 0: the extent of inputs[like_input],
  // or when that is -1, at most `limit` (the whole extent by default).
  struct CropExtent {
    int like_input = -1;
    std::int64_t limit = std::numeric_limits<std::int64_t>::max();
  };
  CropExtent crop[2];

  // kBatchNorm
  const float* gamma = nullptr;
  const float* beta = nullptr;
  const float* mean = nullptr;
  const float* var = nullptr;
  float eps = 1e-5f;
};

struct Graph {
  std::vector<Node> nodes;
  int input = -1;
  int output = -1;
  std::int64_t input_channels = 0;
  // Weights that passes rewrote (folded) live here; the rest are used in place in the weight file.
  std::vector<std::unique_ptr<kernels::AlignedBuffer>> owned;

  int add(Node node) {
    nodes.push_back(std::move(node));
    return static_cast<int>(nodes.size()) - 1;
  }
  // For each value, the live nodes that read it (as input or residual).
  std::vector<std::vector<int>> users() const;
  // Points every reader of `from` (and the output) at `to`.
  void replace_uses(int from, int to);
  // Live nodes ordered so each comes after everything it reads, keeping the build order otherwise.
  std::vector<int> execution_order() const;
  // The channels of value v, whatever the input size.
  std::int64_t channels(int v) const;
};

struct Shape {
  std::int64_t channels = 0, height = 0, width = 0;
  std::int64_t elements() const { return channels * height * width; }
};

// What the engine knows of a value at a prepared size.
struct ValueDesc {
  kernels::DType dtype = kernels::DType::kF32;
  kernels::Layout layout = kernels::Layout::kNchw;
  Shape dims;
  std::size_t bytes() const { return static_cast<std::size_t>(dims.elements()) * kernels::dtype_bytes(dtype); }
};

// Shapes of every live value for one input size. Throws std::invalid_argument when a layer cannot
// take the size (for example a crop to a larger map, or a convolution with no output).
std::vector<Shape> infer_shapes(const Graph& graph, std::int64_t height, std::int64_t width);

}  // namespace lasernet::engine
