// The ONNX importer on models built here node by node, for the cases an exporter rarely writes;
// tests/parity/onnx_parity_test.py runs real torch.onnx.export models against PyTorch.
#include "lasernet/convert/onnx_import.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <onnx/onnx_pb.h>

#include <climits>
#include <string>
#include <vector>

#include "lasernet/model_io/format_error.h"

namespace lasernet::convert {
namespace {

using model_io::LayerOp;
using ::testing::HasSubstr;

class ModelBuilder {
 public:
  explicit ModelBuilder(int opset = 17, std::int64_t channels = 3) {
    model_.set_ir_version(8);
    model_.set_producer_name("test");
    onnx::OperatorSetIdProto* set = model_.add_opset_import();
    set->set_domain("");
    set->set_version(opset);
    input("x", channels);
  }

  // A range-image input of fixed channels and symbolic height and width.
  void input(const std::string& name, std::int64_t channels) {
    onnx::ValueInfoProto* v = graph().add_input();
    v->set_name(name);
    onnx::TypeProto_Tensor* t = v->mutable_type()->mutable_tensor_type();
    t->set_elem_type(onnx::TensorProto::FLOAT);
    onnx::TensorShapeProto* shape = t->mutable_shape();
    shape->add_dim()->set_dim_value(1);
    if (channels > 0)
      shape->add_dim()->set_dim_value(channels);
    else
      shape->add_dim()->set_dim_param("channels");
    shape->add_dim()->set_dim_param("height");
    shape->add_dim()->set_dim_param("width");
  }

  onnx::TensorProto& floats(const std::string& name, const std::vector<std::int64_t>& dims, float value = 0.5f) {
    onnx::TensorProto* t = graph().add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::FLOAT);
    std::int64_t n = 1;
    for (std::int64_t d : dims) t->add_dims(d), n *= d;
    for (std::int64_t i = 0; i < n; ++i) t->add_float_data(value);
    return *t;
  }

  onnx::TensorProto& integers(const std::string& name, const std::vector<std::int64_t>& values) {
    onnx::TensorProto* t = graph().add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::INT64);
    t->add_dims(static_cast<std::int64_t>(values.size()));
    for (std::int64_t v : values) t->add_int64_data(v);
    return *t;
  }

  // A rank-0 INT64 tensor: the index exporters gather a shape's element with.
  void scalar(const std::string& name, std::int64_t value) {
    onnx::TensorProto* t = graph().add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::INT64);
    t->add_int64_data(value);
  }

  onnx::NodeProto& node(const std::string& op, const std::vector<std::string>& inputs, const std::string& output) {
    onnx::NodeProto* n = graph().add_node();
    n->set_op_type(op);
    n->set_name(output + "_node");
    for (const std::string& in : inputs) n->add_input(in);
    n->add_output(output);
    return *n;
  }

  // A 3x3 convolution with padding 1 from `in` channels to `out`, weights `name`.w.
  onnx::NodeProto& conv(const std::string& input, const std::string& output, std::int64_t in, std::int64_t out) {
    floats(output + ".w", {out, in, 3, 3});
    onnx::NodeProto& n = node("Conv", {input, output + ".w"}, output);
    ints(n, "pads", {1, 1, 1, 1});
    return n;
  }

  static void ints(onnx::NodeProto& n, const std::string& name, const std::vector<std::int64_t>& values) {
    onnx::AttributeProto* a = n.add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INTS);
    for (std::int64_t v : values) a->add_ints(v);
  }

  static void integer(onnx::NodeProto& n, const std::string& name, std::int64_t value) {
    onnx::AttributeProto* a = n.add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(value);
  }

  void output(const std::string& name) { graph().add_output()->set_name(name); }

  onnx::GraphProto& graph() { return *model_.mutable_graph(); }

  OnnxImport import() const {
    const std::string bytes = model_.SerializeAsString();
    return import_onnx(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), "m.onnx", "");
  }

  std::string error() const {
    try {
      import();
    } catch (const model_io::FormatError& e) {
      return e.what();
    }
    return "no error";
  }

 private:
  onnx::ModelProto model_;
};

TEST(OnnxImport, AShapeChainBecomesACropToTheExtentItMeasures) {
  ModelBuilder m(11);
  m.conv("x", "c", 3, 4);
  m.node("Shape", {"x"}, "s");
  m.scalar("three", 3);
  onnx::NodeProto& gather = m.node("Gather", {"s", "three"}, "g");
  ModelBuilder::integer(gather, "axis", 0);
  onnx::NodeProto& unsqueeze = m.node("Unsqueeze", {"g"}, "u");
  ModelBuilder::ints(unsqueeze, "axes", {0});
  m.integers("zero", {0});
  m.integers("axis3", {3});
  m.node("Slice", {"c", "zero", "u", "axis3"}, "cropped_w");
  m.integers("five", {5});
  m.integers("axis2", {2});
  m.node("Slice", {"cropped_w", "zero", "five", "axis2"}, "cropped");
  m.output("cropped");
  const OnnxImport got = m.import();
  ASSERT_EQ(got.graph.layers.size(), 3u);
  EXPECT_EQ(got.graph.layers[1].op, LayerOp::kCrop);
  EXPECT_EQ(got.graph.layers[1].width.like, "x");
  EXPECT_EQ(got.graph.layers[1].height.limit, model_io::CropExtent::kWhole);
  EXPECT_EQ(got.graph.layers[2].height.limit, 5);
  EXPECT_TRUE(got.graph.layers[2].width.like.empty());
  EXPECT_EQ(got.graph.output, got.graph.layers[2].name);
  EXPECT_EQ(got.input_channels, 3);
  EXPECT_EQ(got.input_height, 0);
  EXPECT_EQ(got.opset, 11);
  EXPECT_EQ(model_io::check_graph(got.graph, 3, "m").back(), 4);
}

TEST(OnnxImport, ShapeArithmeticOutsideWhatACropNeedsIsRefused) {
  // Gather with a 1-element index list gives a 1-D vector; unsqueezing that would be a matrix.
  ModelBuilder m(11);
  m.conv("x", "c", 3, 4);
  m.node("Shape", {"x"}, "s");
  m.integers("three", {3});
  m.node("Gather", {"s", "three"}, "g");
  ModelBuilder::ints(m.node("Unsqueeze", {"g"}, "u"), "axes", {0});
  EXPECT_THAT(m.error(), HasSubstr("node 'u_node' (op Unsqueeze, inputs g) reshapes a shape vector"));
}

TEST(OnnxImport, SlicesThatAreNotCropsFromZeroAreRefused) {
  auto slice = [](std::vector<std::int64_t> starts, std::vector<std::int64_t> ends, std::vector<std::int64_t> axes,
                  std::vector<std::int64_t> steps) {
    ModelBuilder m;
    m.conv("x", "c", 3, 4);
    m.integers("starts", starts);
    m.integers("ends", ends);
    m.integers("axes", axes);
    m.integers("steps", steps);
    m.node("Slice", {"c", "starts", "ends", "axes", "steps"}, "y");
    m.output("y");
    return m;
  };
  EXPECT_THAT(slice({1}, {5}, {3}, {1}).error(), HasSubstr("slices axis 3 from 1 or with a step other than 1"));
  EXPECT_THAT(slice({0}, {8}, {2}, {2}).error(), HasSubstr("slices axis 2 from 0 or with a step other than 1"));
  EXPECT_THAT(slice({0}, {-1}, {-1}, {1}).error(), HasSubstr("has the negative end -1"));
  EXPECT_THAT(slice({0}, {2}, {1}, {1}).error(), HasSubstr("slices the channel axis"));
  EXPECT_THAT(slice({0}, {4}, {7}, {1}).error(), HasSubstr("slices axis 7 of a rank-4 value"));
  // All channels, or everything along an axis (INT64_MAX, as exporters write `:`): no layer at all.
  for (const std::int64_t end : {std::int64_t{4}, std::int64_t{INT64_MAX}}) {
    ModelBuilder m = slice({0}, {end}, {1}, {1});
    const OnnxImport got = m.import();
    ASSERT_EQ(got.graph.layers.size(), 1u) << end;
    EXPECT_EQ(got.graph.output, got.graph.layers[0].name);
  }
}

TEST(OnnxImport, WhatTheOutputDoesNotNeedIsDroppedAndIdentityIsAnAlias) {
  ModelBuilder m;
  m.conv("x", "used", 3, 4);
  m.conv("x", "dangling", 3, 6);
  m.node("Identity", {"used"}, "alias");
  m.node("Relu", {"alias"}, "y");
  m.output("y");
  const OnnxImport got = m.import();
  ASSERT_EQ(got.graph.layers.size(), 2u);
  EXPECT_EQ(got.graph.layers[0].name, "used_node");
  EXPECT_EQ(got.graph.layers[1].inputs, std::vector<std::string>{"used_node"});
  ASSERT_EQ(got.parameters.size(), 1u);
  EXPECT_EQ(got.parameters[0].name, "used.w");
  EXPECT_EQ(got.parameters[0].shape, (std::vector<std::int64_t>{4, 3, 3, 3}));
  EXPECT_EQ(got.parameters[0].values.size(), 4u * 3 * 3 * 3);
}

TEST(OnnxImport, AConstantNodeCanHoldTheWeights) {
  ModelBuilder m;
  onnx::NodeProto& constant = m.node("Constant", {}, "w");
  onnx::AttributeProto* value = constant.add_attribute();
  value->set_name("value");
  value->set_type(onnx::AttributeProto::TENSOR);
  onnx::TensorProto* t = value->mutable_t();
  t->set_data_type(onnx::TensorProto::FLOAT);
  for (std::int64_t d : {2, 3, 1, 1}) t->add_dims(d);
  const float weights[6] = {1, 2, 3, 4, 5, 6};
  t->set_raw_data(std::string(reinterpret_cast<const char*>(weights), sizeof weights));
  m.node("Conv", {"x", "w"}, "y");
  m.output("y");
  const OnnxImport got = m.import();
  ASSERT_EQ(got.parameters.size(), 1u);
  EXPECT_EQ(got.parameters[0].name, "w");
  EXPECT_EQ(got.parameters[0].values, (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(got.graph.layers[0].weight, "w");
}

TEST(OnnxImport, AttributesAndShapesTheEngineCannotHonourAreRefusedByName) {
  {
    ModelBuilder m;
    ModelBuilder::ints(m.conv("x", "y", 3, 4), "kernel_shape", {5, 5});
    EXPECT_THAT(m.error(), HasSubstr("node 'y_node' (op Conv, inputs x, y.w) has a kernel_shape that disagrees"));
  }
  {
    ModelBuilder m;
    onnx::NodeProto& n = m.conv("x", "y", 3, 4);
    onnx::AttributeProto* a = n.add_attribute();
    a->set_name("auto_pad");
    a->set_type(onnx::AttributeProto::STRING);
    a->set_s("SAME_UPPER");
    EXPECT_THAT(m.error(), HasSubstr("has auto_pad SAME_UPPER"));
  }
  {
    ModelBuilder m;
    m.floats("b", {5});
    m.conv("x", "y", 3, 4).add_input("b");
    EXPECT_THAT(m.error(), HasSubstr("has a bias of 5 for 4 channels"));
  }
  {
    ModelBuilder m;
    m.conv("x", "c", 3, 4);
    for (const char* p : {"g", "b", "mean", "var"}) m.floats(p, {4});
    ModelBuilder::integer(m.node("BatchNormalization", {"c", "g", "b", "mean", "var"}, "y"), "training_mode", 1);
    EXPECT_THAT(m.error(), HasSubstr("is in training mode"));
  }
  {
    ModelBuilder m;
    m.conv("x", "c", 3, 4);
    m.node("Add", {"c", "x"}, "y");
    EXPECT_THAT(m.error(), HasSubstr("adds values of 4 and 3 channels; the engine does not broadcast"));
  }
  {
    ModelBuilder m;
    m.floats("bias", {1, 3, 1, 1});
    m.node("Add", {"x", "bias"}, "y");
    EXPECT_THAT(m.error(), HasSubstr("takes the constant 'bias' as input 1"));
  }
  {
    ModelBuilder m;
    ModelBuilder::integer(m.node("Relu", {"x"}, "y"), "alpha", 1);
    EXPECT_THAT(m.error(), HasSubstr("has the attribute 'alpha', which the engine does not implement"));
  }
  {
    ModelBuilder m;
    m.floats("w", {4, 3, 3, 3});
    ModelBuilder::ints(m.node("ConvTranspose", {"x", "w"}, "y"), "output_shape", {8, 8});
    EXPECT_THAT(m.error(), HasSubstr("has output_shape"));
  }
  {
    ModelBuilder m;
    m.node("Relu", {"x"}, "y").set_domain("com.microsoft");
    EXPECT_THAT(m.error(), HasSubstr("node 'y_node' (op Relu, inputs x) is of the operator domain 'com.microsoft'"));
  }
  {
    // Found by fuzz_onnx: a name that is not UTF-8 cannot go into the configuration's JSON.
    ModelBuilder m;
    m.node("Relu", {"x"}, "y\xff");
    EXPECT_THAT(m.error(), HasSubstr("has a name that is not UTF-8"));
  }
  {
    ModelBuilder m;
    m.node("Relu", {"x"}, std::string(4097, 'n'));
    EXPECT_THAT(m.error(), HasSubstr("has a name of 4102 bytes, more than 4096"));  // the node's: output + "_node"
  }
  {
    ModelBuilder m;
    m.node("Relu", {"nothing"}, "y");
    EXPECT_THAT(m.error(), HasSubstr("reads 'nothing', which no earlier node, initializer or input defines"));
  }
}

TEST(OnnxImport, TensorsWhoseBytesDisagreeWithTheirShapeAreRefused) {
  {
    ModelBuilder m;
    m.conv("x", "y", 3, 4);
    m.graph().mutable_initializer(0)->add_float_data(1.0f);
    EXPECT_THAT(m.error(), HasSubstr("initializer 'y.w' holds 109 elements, its shape [4, 3, 3, 3] needs 108"));
  }
  {
    ModelBuilder m;
    onnx::TensorProto& t = m.integers("ends", {});
    t.set_raw_data(std::string(7, '\0'));
    t.set_dims(0, 1);
    EXPECT_THAT(m.error(), HasSubstr("initializer 'ends' holds 7 bytes of data, its shape [1] needs 8"));
  }
  {
    ModelBuilder m;
    onnx::TensorProto& t = m.floats("huge", {});
    t.add_dims(1 << 20);
    t.add_dims(1 << 20);
    EXPECT_THAT(m.error(), HasSubstr("beyond the limit of 1073741824 elements"));
  }
  {
    ModelBuilder m;
    onnx::TensorProto& t = m.floats("w", {4, 3, 3, 3});
    t.clear_float_data();
    t.set_data_location(onnx::TensorProto::EXTERNAL);
    onnx::StringStringEntryProto* e = t.add_external_data();
    e->set_key("location");
    e->set_value("w.bin");
    EXPECT_THAT(
        m.error(),
        HasSubstr("initializer 'w' is stored in the external file 'w.bin', and external data is not read here"));
  }
  {
    ModelBuilder m;
    onnx::TensorProto& t = m.floats("w", {2});
    t.set_data_type(onnx::TensorProto::DOUBLE);
    EXPECT_THAT(m.error(), HasSubstr("initializer 'w' has data type DOUBLE"));
  }
}

TEST(OnnxImport, TheGraphMustBeOneRangeImageInAndOneMapOut) {
  {
    ModelBuilder m;
    m.input("second", 3);
    EXPECT_THAT(m.error(), HasSubstr("has the graph inputs 'x' and 'second'"));
  }
  {
    ModelBuilder m(17, 0);
    EXPECT_THAT(m.error(), HasSubstr("graph input 'x' must have a fixed channel count"));
  }
  {
    ModelBuilder m;
    m.output("x");
    EXPECT_THAT(m.error(), HasSubstr("graph output 'x' is not computed from the input by any layer"));
  }
  {
    ModelBuilder m;
    m.conv("x", "y", 3, 4);
    EXPECT_THAT(m.error(), HasSubstr("has 0 graph outputs"));
  }
  const std::string garbage = "\xff\xff\xff\xff not a protobuf";
  EXPECT_THAT([&] { import_onnx(reinterpret_cast<const std::uint8_t*>(garbage.data()), garbage.size(), "g.onnx", ""); },
              ::testing::ThrowsMessage<model_io::FormatError>(HasSubstr("g.onnx: is not an ONNX model")));
}

}  // namespace
}  // namespace lasernet::convert
