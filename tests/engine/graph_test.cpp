// The engine's graph on hand-built graphs: readers, rewiring, order and shapes, each checked
// against what the graph was built to be.
#include "graph.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>

namespace lasernet::engine {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

Node conv_node(const std::string& name, int input, std::int64_t in_c, std::int64_t out_c, std::int64_t k,
               std::int64_t stride_w = 1) {
  Node n;
  n.kind = NodeKind::kConv;
  n.name = name;
  n.inputs = {input};
  n.window.in_channels = in_c;
  n.window.out_channels = out_c;
  n.window.kernel_h = n.window.kernel_w = k;
  n.window.pad_h = n.window.pad_w = k / 2;
  n.window.stride_w = stride_w;
  return n;
}

Node node(NodeKind kind, const std::string& name, std::vector<int> inputs) {
  Node n;
  n.kind = kind;
  n.name = name;
  n.inputs = std::move(inputs);
  return n;
}

// input(3) -> a: conv 3->4 -> b: relu -> c: add(b, d) <- d: conv 3->4 (built last, read earlier)
Graph diamond() {
  Graph g;
  g.input_channels = 3;
  g.input = g.add(node(NodeKind::kInput, "input", {}));
  const int a = g.add(conv_node("a", g.input, 3, 4, 3));
  const int b = g.add(node(NodeKind::kRelu, "b", {a}));
  g.output = g.add(node(NodeKind::kAdd, "c", {b, 4}));
  g.add(conv_node("d", g.input, 3, 4, 1));
  return g;
}

TEST(Graph, UsersListEveryReaderIncludingResiduals) {
  Graph g = diamond();
  g.nodes[1].residual = 4;  // a reads d as its residual too
  const auto users = g.users();
  EXPECT_THAT(users[0], ElementsAre(1, 4));
  EXPECT_THAT(users[4], ElementsAre(1, 3));
  EXPECT_TRUE(users[3].empty());
  g.nodes[3].removed = true;  // a removed node reads nothing
  EXPECT_THAT(g.users()[4], ElementsAre(1));
}

TEST(Graph, ReplaceUsesRewiresInputsResidualsAndTheOutput) {
  Graph g = diamond();
  g.nodes[1].residual = 4;
  g.replace_uses(4, 2);
  EXPECT_THAT(g.nodes[3].inputs, ElementsAre(2, 2));
  EXPECT_EQ(g.nodes[1].residual, 2);
  g.replace_uses(3, 2);
  EXPECT_EQ(g.output, 2);
}

TEST(Graph, ExecutionOrderPutsReadersAfterWhatTheyReadAndRefusesCycles) {
  Graph g = diamond();
  // d (4) is built after c (3) but c reads it; otherwise the build order is kept.
  EXPECT_THAT(g.execution_order(), ElementsAre(0, 1, 2, 4, 3));
  g.nodes[1].inputs = {3};  // a reads c, which reads a through b
  EXPECT_THROW(g.execution_order(), std::logic_error);
}

TEST(Graph, ShapesFollowEachKindAndMismatchesAreNamed) {
  Graph g = diamond();
  const auto shapes = infer_shapes(g, 8, 16);
  for (int v : {1, 2, 3, 4}) {
    EXPECT_EQ(shapes[v].channels, 4) << v;
    EXPECT_EQ(shapes[v].height, 8) << v;
    EXPECT_EQ(shapes[v].width, 16) << v;
  }
  // A stride-2 column convolution halves the width: (16 + 2 - 3) / 2 + 1 = 8.
  g.nodes[4] = conv_node("d", g.input, 3, 4, 3, 2);
  EXPECT_THAT([&] { infer_shapes(g, 8, 16); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("c: adds values of different shapes")));
  const int concat = g.add(node(NodeKind::kConcat, "cat", {1, 4}));
  g.output = concat;
  g.nodes[3].removed = true;
  EXPECT_THAT([&] { infer_shapes(g, 8, 16); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("cat: concatenates maps of different sizes")));
  g.nodes[concat] = node(NodeKind::kCrop, "crop", {1, 4});
  g.nodes[concat].crop[0].like_input = g.nodes[concat].crop[1].like_input = 1;
  const auto cropped = infer_shapes(g, 8, 16);
  EXPECT_EQ(cropped[concat].channels, 4);
  EXPECT_EQ(cropped[concat].width, 8);
  // A fixed end is clamped to the extent, as ONNX's Slice clamps it; the height is kept whole.
  g.nodes[concat].crop[0].like_input = g.nodes[concat].crop[1].like_input = -1;
  g.nodes[concat].crop[1].limit = 5;
  EXPECT_EQ(infer_shapes(g, 8, 16)[concat].width, 5);
  g.nodes[concat].crop[1].limit = 99;
  EXPECT_EQ(infer_shapes(g, 8, 16)[concat].width, 16);
  EXPECT_EQ(infer_shapes(g, 8, 16)[concat].height, 8);
  g.nodes[concat].crop[1].limit = 0;
  EXPECT_THAT([&] { infer_shapes(g, 8, 16); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("crop: crops a 8x16 map to nothing")));
  g.nodes[concat].inputs = {4, 1};
  g.nodes[concat].crop[1].like_input = 1;
  EXPECT_THAT([&] { infer_shapes(g, 8, 16); }, ::testing::ThrowsMessage<std::invalid_argument>(
                                                   HasSubstr("crop: cannot crop a 8x8 map to the width 16 of a")));
  g.nodes[1].window.in_channels = 5;
  EXPECT_THAT([&] { infer_shapes(g, 8, 16); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("a: input has 3 channels, expected 5")));
}

}  // namespace
}  // namespace lasernet::engine
