// The load-time rewrites on hand-built graphs: what each pass folds or fuses, what it must leave
// alone (a value with a second reader, the graph's output), and that folding keeps the numbers.
#include "passes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace lasernet::engine {
namespace {

struct Parameters {
  std::vector<float> weight, gamma{2.0f, 0.5f}, beta{1.0f, -1.0f}, mean{0.25f, -0.5f}, var{4.0f, 0.25f};
};

Node input_node() {
  Node n;
  n.kind = NodeKind::kInput;
  n.name = "input";
  return n;
}

// input(1) -> conv 1->2 (1x1, no bias) -> bn -> relu, the relu the output.
struct Fixture {
  Parameters p;
  Graph g;
  int conv = -1, bn = -1, relu = -1;

  Fixture() {
    p.weight = {3.0f, -2.0f};
    g.input_channels = 1;
    g.input = g.add(input_node());
    Node c;
    c.kind = NodeKind::kConv;
    c.name = "conv";
    c.inputs = {g.input};
    c.window.in_channels = 1;
    c.window.out_channels = 2;
    c.window.kernel_h = c.window.kernel_w = 1;
    c.weight = p.weight.data();
    conv = g.add(c);
    Node b;
    b.kind = NodeKind::kBatchNorm;
    b.name = "bn";
    b.inputs = {conv};
    b.gamma = p.gamma.data(), b.beta = p.beta.data(), b.mean = p.mean.data(), b.var = p.var.data();
    b.eps = 0.0f;
    bn = g.add(b);
    Node r;
    r.kind = NodeKind::kRelu;
    r.name = "relu";
    r.inputs = {bn};
    relu = g.add(r);
    g.output = relu;
  }
};

TEST(Passes, FoldsBatchNormIntoItsConvolutionWithTheSameNumbers) {
  Fixture f;
  ASSERT_EQ(fold_batch_norms(f.g), 1);
  const Node& conv = f.g.nodes[f.conv];
  EXPECT_TRUE(f.g.nodes[f.bn].removed);
  EXPECT_EQ(f.g.nodes[f.relu].inputs[0], f.conv);
  EXPECT_EQ(conv.name, "conv+bn");
  // By hand, channel c: gamma / sqrt(var) * (w x - mean) + beta. Channel 0: scale 1, channel 1: 1.
  for (int c = 0; c < 2; ++c) {
    const double scale = f.p.gamma[c] / std::sqrt(static_cast<double>(f.p.var[c]));
    EXPECT_FLOAT_EQ(conv.weight[c], static_cast<float>(scale * f.p.weight[c])) << c;
    EXPECT_FLOAT_EQ(conv.bias[c], static_cast<float>(f.p.beta[c] - scale * f.p.mean[c])) << c;
  }
  EXPECT_EQ(f.p.weight, (std::vector<float>{3.0f, -2.0f}));  // the file's weights are not written
}

TEST(Passes, LeavesABatchNormWhoseConvolutionHasAnotherReader) {
  Fixture f;
  Node second;
  second.kind = NodeKind::kRelu;
  second.name = "other";
  second.inputs = {f.conv};
  f.g.add(second);
  EXPECT_EQ(fold_batch_norms(f.g), 0);
  EXPECT_FALSE(f.g.nodes[f.bn].removed);
}

TEST(Passes, FusesTheAddThenTheReluIntoTheConvolution) {
  Fixture f;
  fold_batch_norms(f.g);
  // conv -> add(conv, input) -> relu
  Node add;
  add.kind = NodeKind::kAdd;
  add.name = "add";
  add.inputs = {f.conv, f.g.input};
  const int a = f.g.add(add);
  f.g.nodes[f.relu].inputs = {a};
  ASSERT_EQ(fuse_epilogues(f.g), 2);
  const Node& conv = f.g.nodes[f.conv];
  EXPECT_EQ(conv.residual, f.g.input);
  EXPECT_TRUE(conv.relu);
  EXPECT_EQ(conv.name, "conv+bn+add+relu");
  EXPECT_EQ(f.g.output, f.conv);
  EXPECT_TRUE(f.g.nodes[a].removed && f.g.nodes[f.relu].removed);
}

TEST(Passes, NeverFusesAwayTheOutputOrAValueReadTwice) {
  Fixture f;
  f.g.output = f.bn;  // the batch norm's value is the output: the ReLU after it is a separate step
  fold_batch_norms(f.g);
  EXPECT_EQ(fuse_epilogues(f.g), 0);
  Fixture twice;
  Node other;
  other.kind = NodeKind::kRelu;
  other.name = "other";
  other.inputs = {twice.bn};
  twice.g.add(other);
  EXPECT_EQ(fuse_epilogues(twice.g), 0);
  EXPECT_FALSE(twice.g.nodes[twice.bn].relu);
}

}  // namespace
}  // namespace lasernet::engine
