// The ONNX route of lasernet-convert. Protobuf decoding is libonnx's (Debian libonnx-dev); what is
// checked here is everything protobuf cannot know: ops, attributes, shapes, byte counts, paths.
#include "lasernet/convert/onnx_import.h"

#include <onnx/onnx_pb.h>

#include <algorithm>
#include <climits>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <unordered_map>

#include "lasernet/model_io/file_bytes.h"
#include "lasernet/model_io/format_error.h"
#include "utf8.h"

namespace lasernet::convert {
namespace {

using model_io::FormatError;
using model_io::LayerOp;
using model_io::LayerSpec;

// One element of an integer vector that exporters compute from shapes: a number, or the extent of
// an activation along an axis (what Shape produces before the input size is known).
struct Dim {
  std::int64_t constant = 0;
  std::string of;  // the engine value whose extent this is; empty for a constant
  int axis = -1;
};

// What an ONNX value name stands for while the graph is read.
struct Value {
  enum class Kind { kActivation, kFloats, kIntegers } kind = Kind::kActivation;
  std::string engine_name;  // kActivation: the engine value; kFloats: the parameter's name
  std::int64_t channels = 0;
  std::vector<std::int64_t> shape;  // kFloats
  std::vector<float> floats;
  std::vector<Dim> integers;  // kIntegers
  bool scalar = false;        // kIntegers of rank 0
};

constexpr const char* kSupported =
    "the engine runs Conv, ConvTranspose, BatchNormalization, Relu, Add, Concat, Slice over height and width, and "
    "Identity, and evaluates Constant, Shape, Gather, Unsqueeze, Squeeze, Concat and Cast where they compute a Slice's "
    "bounds";

std::string shape_text(const google::protobuf::RepeatedField<std::int64_t>& dims) {
  return model_io::shape_to_string({dims.begin(), dims.end()});
}

class Importer {
 public:
  Importer(std::string source, std::string folder) : source_(std::move(source)), folder_(std::move(folder)) {}

  OnnxImport run(const onnx::ModelProto& model) {
    OnnxImport result;
    result.producer = model.producer_name() + (model.producer_version().empty() ? "" : " " + model.producer_version());
    for (const onnx::OperatorSetIdProto& set : model.opset_import())
      if (set.domain().empty() || set.domain() == "ai.onnx") result.opset = set.version();
    if (result.opset == 0) fail("imports no version of the default ONNX operator set (ai.onnx)");
    const onnx::GraphProto& graph = model.graph();
    if (graph.sparse_initializer_size() > 0) fail("has sparse initializers, which the engine does not read");
    if (static_cast<std::size_t>(graph.node_size()) > kMaxOnnxNodes)
      fail("has " + std::to_string(graph.node_size()) + " nodes, more than the limit " + std::to_string(kMaxOnnxNodes));
    if (static_cast<std::size_t>(graph.initializer_size()) > kMaxOnnxInitializers)
      fail("has " + std::to_string(graph.initializer_size()) + " initializers, more than the limit " +
           std::to_string(kMaxOnnxInitializers));
    for (const onnx::TensorProto& t : graph.initializer())
      define(t.name(), constant(t, "initializer '" + t.name() + "'"));
    read_input(graph, result);
    for (const onnx::NodeProto& node : graph.node()) import_node(node);
    if (graph.output_size() != 1)
      fail("has " + std::to_string(graph.output_size()) + " graph outputs; a LaserNet has one, the head");
    const Value& out = lookup(graph.output(0).name(), "the graph output");
    if (out.kind != Value::Kind::kActivation || out.engine_name == layers_input_)
      fail("graph output '" + graph.output(0).name() + "' is not computed from the input by any layer");
    result.graph.input = layers_input_;
    result.graph.output = out.engine_name;
    result.graph.layers = live_layers(out.engine_name);
    std::set<std::string> read;
    for (const LayerSpec& l : result.graph.layers)
      for (const std::string* p : {&l.weight, &l.bias, &l.gamma, &l.beta, &l.mean, &l.var})
        if (!p->empty()) read.insert(*p);
    for (auto& [name, p] : parameters_)
      if (read.count(name)) result.parameters.push_back(std::move(p));
    return result;
  }

 private:
  [[noreturn]] void fail(const std::string& problem) const { throw FormatError(source_ + ": " + problem); }

  [[noreturn]] void fail(const onnx::NodeProto& node, const std::string& problem) const {
    std::string inputs;
    for (const std::string& in : node.input()) inputs += (inputs.empty() ? "" : ", ") + in;
    fail("node '" + node.name() + "' (op " + node.op_type() + ", inputs " + (inputs.empty() ? "none" : inputs) + ") " +
         problem);
  }

  void check_name(const std::string& name) const {
    if (name.empty()) fail("has a value, node or initializer with an empty name");
    if (name.size() > model_io::kMaxNameBytes)
      fail("has a name of " + std::to_string(name.size()) + " bytes, more than " +
           std::to_string(model_io::kMaxNameBytes) + ": '" + name.substr(0, 80) + "...'");
    if (!valid_utf8(name)) fail("has a name that is not UTF-8 (a value, node or initializer name)");
  }

  void define(const std::string& name, Value value) {
    check_name(name);
    if (!values_.emplace(name, std::move(value)).second) fail("defines the value '" + name + "' twice");
  }

  const Value& lookup(const std::string& name, const std::string& reader) const {
    const auto it = values_.find(name);
    if (it == values_.end())
      fail(reader + " reads '" + name + "', which no earlier node, initializer or input defines");
    return it->second;
  }

  // --- tensors ---

  std::vector<std::uint8_t> external_bytes(const onnx::TensorProto& t, const std::string& what,
                                           std::uint64_t expected) {
    std::string location;
    std::uint64_t offset = 0, length = expected;
    bool has_length = false;
    for (const onnx::StringStringEntryProto& e : t.external_data()) {
      try {
        if (e.key() == "location")
          location = e.value();
        else if (e.key() == "offset")
          offset = std::stoull(e.value());
        else if (e.key() == "length")
          length = std::stoull(e.value()), has_length = true;
      } catch (const std::exception&) {
        fail(what + " has external data " + e.key() + " '" + e.value() + "', not a byte count");
      }
    }
    if (location.empty()) fail(what + " is stored as external data without a location");
    if (folder_.empty())
      fail(what + " is stored in the external file '" + location + "', and external data is not read here");
    namespace fs = std::filesystem;
    const fs::path relative(location);
    if (relative.is_absolute() || relative.has_root_name())
      fail(what + " names the external file '" + location + "' by an absolute path; it must lie in the model's folder");
    std::error_code ec;
    const fs::path folder = fs::weakly_canonical(fs::path(folder_), ec);
    const fs::path file = fs::weakly_canonical(fs::path(folder_) / relative, ec);
    const auto [end, _] = std::mismatch(folder.begin(), folder.end(), file.begin(), file.end());
    if (ec || end != folder.end())
      fail(what + " names the external file '" + location + "', which lies outside the model's folder " +
           folder.string());
    if (has_length && length != expected)
      fail(what + " has an external length of " + std::to_string(length) + " bytes, its shape needs " +
           std::to_string(expected));
    const std::uint64_t size = fs::is_regular_file(file, ec) ? fs::file_size(file, ec) : 0;
    if (ec || size == 0) fail(what + ": its external file " + file.string() + " is missing or not a regular file");
    if (offset > size || expected > size - offset)
      fail(what + " needs bytes [" + std::to_string(offset) + ", " + std::to_string(offset + expected) + ") of " +
           file.string() + ", which has " + std::to_string(size));
    std::vector<std::uint8_t> bytes(expected);
    std::ifstream in(file, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(offset));
    in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(expected));
    if (!in) fail(what + ": reading " + file.string() + " failed");
    return bytes;
  }

  Value constant(const onnx::TensorProto& t, const std::string& what) {
    if (t.has_segment()) fail(what + " is segmented, which the engine does not read");
    if (t.dims_size() > 8) fail(what + " has rank " + std::to_string(t.dims_size()));
    std::int64_t count = 1;
    for (std::int64_t d : t.dims()) {
      if (d < 0 || d > kMaxOnnxTensorElements || count * std::max<std::int64_t>(d, 1) > kMaxOnnxTensorElements)
        fail(what + " has shape " + shape_text(t.dims()) + ", beyond the limit of " +
             std::to_string(kMaxOnnxTensorElements) + " elements");
      count *= d;
    }
    const bool is_float = t.data_type() == onnx::TensorProto::FLOAT;
    const bool is_int = t.data_type() == onnx::TensorProto::INT64 || t.data_type() == onnx::TensorProto::INT32;
    if (!is_float && !is_int)
      fail(what + " has data type " +
           onnx::TensorProto_DataType_Name(static_cast<onnx::TensorProto_DataType>(t.data_type())) +
           "; the engine reads FLOAT parameters and INT64 or INT32 shape constants");
    const std::uint64_t element_bytes = t.data_type() == onnx::TensorProto::INT64 ? 8 : 4;
    const std::uint64_t expected = static_cast<std::uint64_t>(count) * element_bytes;
    std::vector<std::uint8_t> raw;
    const bool external = t.data_location() == onnx::TensorProto::EXTERNAL;
    if (external) {
      raw = external_bytes(t, what, expected);
    } else if (t.has_raw_data()) {
      if (t.raw_data().size() != expected)
        fail(what + " holds " + std::to_string(t.raw_data().size()) + " bytes of data, its shape " +
             shape_text(t.dims()) + " needs " + std::to_string(expected));
      raw.assign(t.raw_data().begin(), t.raw_data().end());
    }
    const std::int64_t typed = is_float                                    ? t.float_data_size()
                               : t.data_type() == onnx::TensorProto::INT64 ? t.int64_data_size()
                                                                           : t.int32_data_size();
    if (raw.empty() && typed != count)
      fail(what + " holds " + std::to_string(typed) + " elements, its shape " + shape_text(t.dims()) + " needs " +
           std::to_string(count));
    Value v;
    if (is_float) {
      v.kind = Value::Kind::kFloats;
      v.engine_name = t.name();
      v.shape.assign(t.dims().begin(), t.dims().end());
      v.floats.resize(static_cast<std::size_t>(count));
      if (!raw.empty())
        std::memcpy(v.floats.data(), raw.data(), raw.size());
      else
        std::copy(t.float_data().begin(), t.float_data().end(), v.floats.begin());
      return v;
    }
    v.kind = Value::Kind::kIntegers;
    if (t.dims_size() > 1)
      fail(what + " is an integer tensor of rank " + std::to_string(t.dims_size()) +
           "; shape constants have rank 0 or 1");
    v.scalar = t.dims_size() == 0;
    for (std::int64_t i = 0; i < count; ++i) {
      std::int64_t x = 0;
      if (raw.empty())
        x = t.data_type() == onnx::TensorProto::INT64 ? t.int64_data(static_cast<int>(i))
                                                      : t.int32_data(static_cast<int>(i));
      else if (element_bytes == 8)
        std::memcpy(&x, raw.data() + 8 * i, 8);
      else {
        std::int32_t y;
        std::memcpy(&y, raw.data() + 4 * i, 4);
        x = y;
      }
      v.integers.push_back({x, "", -1});
    }
    return v;
  }

  // --- the graph's input ---

  void read_input(const onnx::GraphProto& graph, OnnxImport& result) {
    std::set<std::string> initialized;
    for (const onnx::TensorProto& t : graph.initializer()) initialized.insert(t.name());
    const onnx::ValueInfoProto* input = nullptr;
    for (const onnx::ValueInfoProto& v : graph.input()) {
      if (initialized.count(v.name())) continue;  // older exporters list initializers as inputs too
      if (input != nullptr)
        fail("has the graph inputs '" + input->name() + "' and '" + v.name() +
             "'; a LaserNet has one, the range image");
      input = &v;
    }
    if (input == nullptr) fail("has no graph input");
    const std::string what = "graph input '" + input->name() + "'";
    if (!input->type().has_tensor_type() || input->type().tensor_type().elem_type() != onnx::TensorProto::FLOAT)
      fail(what + " is not a FLOAT tensor");
    const onnx::TensorShapeProto& shape = input->type().tensor_type().shape();
    if (shape.dim_size() != 4)
      fail(what + " has rank " + std::to_string(shape.dim_size()) + ", expected 4 (N, C, H, W)");
    auto fixed = [&](int axis) { return shape.dim(axis).has_dim_value() ? shape.dim(axis).dim_value() : 0; };
    result.input_channels = fixed(1);
    if (result.input_channels < 1 || result.input_channels > model_io::kMaxChannels)
      fail(what + " must have a fixed channel count of 1 to " + std::to_string(model_io::kMaxChannels) + ", found " +
           (shape.dim(1).has_dim_value() ? std::to_string(shape.dim(1).dim_value())
                                         : "'" + shape.dim(1).dim_param() + "'"));
    result.input_height = fixed(2);
    result.input_width = fixed(3);
    if (result.input_height < 0 || result.input_width < 0) fail(what + " has a negative extent");
    layers_input_ = input->name();
    Value v;
    v.engine_name = input->name();
    v.channels = result.input_channels;
    channels_[input->name()] = result.input_channels;
    define(input->name(), std::move(v));
  }

  // --- nodes ---

  const onnx::AttributeProto* attribute(const onnx::NodeProto& node, const char* name) const {
    for (const onnx::AttributeProto& a : node.attribute())
      if (a.name() == name) return &a;
    return nullptr;
  }

  std::int64_t int_attribute(const onnx::NodeProto& node, const char* name, std::int64_t fallback) const {
    const onnx::AttributeProto* a = attribute(node, name);
    if (a == nullptr) return fallback;
    if (a->type() != onnx::AttributeProto::INT) fail(node, std::string("has a non-integer attribute ") + name);
    return a->i();
  }

  std::vector<std::int64_t> ints_attribute(const onnx::NodeProto& node, const char* name) const {
    const onnx::AttributeProto* a = attribute(node, name);
    if (a == nullptr) return {};
    if (a->type() != onnx::AttributeProto::INTS) fail(node, std::string("has a non-list attribute ") + name);
    return {a->ints().begin(), a->ints().end()};
  }

  // Refuses any attribute of `node` outside `known`: an attribute the import ignored would change
  // what the node computes without anyone noticing.
  void only_attributes(const onnx::NodeProto& node, const std::vector<std::string>& known) const {
    for (const onnx::AttributeProto& a : node.attribute())
      if (std::find(known.begin(), known.end(), a.name()) == known.end())
        fail(node, "has the attribute '" + a.name() + "', which the engine does not implement");
  }

  const Value& activation(const onnx::NodeProto& node, int k) const {
    if (k >= node.input_size() || node.input(k).empty()) fail(node, "lacks input " + std::to_string(k));
    const Value& v = lookup(node.input(k), "node '" + node.name() + "'");
    if (v.kind != Value::Kind::kActivation)
      fail(node, "takes the constant '" + node.input(k) + "' as input " + std::to_string(k) +
                     ", where the engine needs a value computed from the range image");
    return v;
  }

  const Value& floats(const onnx::NodeProto& node, int k, std::size_t rank) {
    if (k >= node.input_size() || node.input(k).empty()) fail(node, "lacks input " + std::to_string(k));
    const Value& v = lookup(node.input(k), "node '" + node.name() + "'");
    if (v.kind != Value::Kind::kFloats || v.shape.size() != rank)
      fail(node, "needs a FLOAT constant of rank " + std::to_string(rank) + " as input " + std::to_string(k) + " ('" +
                     node.input(k) + "')");
    parameters_.emplace(v.engine_name, ImportedParameter{v.engine_name, v.shape, v.floats});
    return v;
  }

  const Value& integers(const onnx::NodeProto& node, int k) const {
    const Value& v = lookup(node.input(k), "node '" + node.name() + "'");
    if (v.kind != Value::Kind::kIntegers)
      fail(node, "needs integers as input " + std::to_string(k) + " ('" + node.input(k) + "')");
    return v;
  }

  std::string layer_name(const onnx::NodeProto& node) {
    std::string name = node.name().empty() || used_names_.count(node.name()) ? node.output(0) : node.name();
    check_name(name);
    if (!used_names_.insert(name).second) fail(node, "has no name or output name of its own");
    return name;
  }

  void emit(const onnx::NodeProto& node, LayerSpec layer, std::int64_t channels) {
    Value v;
    v.engine_name = layer.name;
    v.channels = channels;
    channels_[layer.name] = channels;
    layers_.push_back(std::move(layer));
    define(node.output(0), std::move(v));
  }

  void single_output(const onnx::NodeProto& node) const {
    if (node.output_size() < 1 || node.output(0).empty()) fail(node, "has no output");
    for (int k = 1; k < node.output_size(); ++k)
      if (!node.output(k).empty())
        fail(node, "has the output '" + node.output(k) + "' besides its first; the engine computes only the first");
  }

  void import_node(const onnx::NodeProto& node) {
    if (!node.domain().empty() && node.domain() != "ai.onnx")
      fail(node, "is of the operator domain '" + node.domain() + "'; " + kSupported);
    single_output(node);
    const std::string& op = node.op_type();
    if (op == "Conv" || op == "ConvTranspose") return conv(node, op == "ConvTranspose");
    if (op == "BatchNormalization") return batch_norm(node);
    if (op == "Relu" || op == "Add" || op == "Concat") return elementwise(node);
    if (op == "Slice") return slice(node);
    if (op == "Identity") {
      only_attributes(node, {});
      return define(node.output(0), lookup(node.input(0), "node '" + node.name() + "'"));
    }
    if (op == "Constant") return constant_node(node);
    if (op == "Shape") return shape(node);
    if (op == "Gather") return gather(node);
    if (op == "Unsqueeze" || op == "Squeeze") return squeeze(node, op == "Unsqueeze");
    if (op == "Cast") return cast(node);
    fail(node, "is not supported: " + std::string(kSupported));
  }

  void conv(const onnx::NodeProto& node, bool transposed) {
    only_attributes(
        node, {"kernel_shape", "strides", "pads", "dilations", "group", "auto_pad", "output_padding", "output_shape"});
    if (!transposed && attribute(node, "output_padding")) fail(node, "has output_padding, which Conv does not take");
    if (const onnx::AttributeProto* a = attribute(node, "auto_pad"); a && a->s() != "NOTSET")
      fail(node, "has auto_pad " + a->s() + "; the engine takes explicit symmetric pads only (auto_pad NOTSET)");
    if (const std::int64_t group = int_attribute(node, "group", 1); group != 1)
      fail(node, "has group " + std::to_string(group) + "; the engine's convolutions are dense (group 1)");
    if (attribute(node, "output_shape"))
      fail(node, "has output_shape, which the engine does not derive; export with output_padding");
    for (std::int64_t d : ints_attribute(node, "dilations"))
      if (d != 1) fail(node, "has dilations other than 1, which no engine kernel implements");
    const Value& x = activation(node, 0);
    const Value& w = floats(node, 1, 4);
    LayerSpec l;
    l.op = transposed ? LayerOp::kConvTranspose : LayerOp::kConv;
    l.name = layer_name(node);
    l.inputs = {x.engine_name};
    l.in_channels = transposed ? w.shape[0] : w.shape[1];
    l.out_channels = transposed ? w.shape[1] : w.shape[0];
    l.kernel_h = w.shape[2], l.kernel_w = w.shape[3];
    if (l.in_channels != x.channels)
      fail(node, "has a weight for " + std::to_string(l.in_channels) + " input channels, its input has " +
                     std::to_string(x.channels));
    if (const auto kernel = ints_attribute(node, "kernel_shape");
        !kernel.empty() && kernel != std::vector<std::int64_t>{l.kernel_h, l.kernel_w})
      fail(node, "has a kernel_shape that disagrees with its weight's " + std::to_string(l.kernel_h) + "x" +
                     std::to_string(l.kernel_w));
    const auto strides = ints_attribute(node, "strides");
    if (!strides.empty() && strides.size() != 2) fail(node, "has strides for other than 2 axes");
    l.stride_h = strides.empty() ? 1 : strides[0], l.stride_w = strides.empty() ? 1 : strides[1];
    const auto pads = ints_attribute(node, "pads");
    if (!pads.empty() && (pads.size() != 4 || pads[0] != pads[2] || pads[1] != pads[3]))
      fail(node, "has asymmetric pads; the engine pads top and bottom, left and right alike");
    l.pad_h = pads.empty() ? 0 : pads[0], l.pad_w = pads.empty() ? 0 : pads[1];
    const auto output_pad = ints_attribute(node, "output_padding");
    if (!output_pad.empty() && output_pad.size() != 2) fail(node, "has output_padding for other than 2 axes");
    l.output_pad_h = output_pad.empty() ? 0 : output_pad[0], l.output_pad_w = output_pad.empty() ? 0 : output_pad[1];
    for (const std::int64_t* v : {&l.kernel_h, &l.kernel_w, &l.pad_h, &l.pad_w})
      if (*v < 0 || *v > model_io::kMaxKernel)
        fail(node, "has a kernel or pad beyond " + std::to_string(model_io::kMaxKernel));
    for (const std::int64_t* v : {&l.stride_h, &l.stride_w})
      if (*v < 1 || *v > model_io::kMaxStride)
        fail(node, "has a stride outside [1, " + std::to_string(model_io::kMaxStride) + "]");
    if (l.output_pad_h < 0 || l.output_pad_w < 0 || l.output_pad_h >= l.stride_h || l.output_pad_w >= l.stride_w)
      fail(node, "has an output_padding outside [0, stride)");
    l.weight = w.engine_name;
    if (node.input_size() > 2 && !node.input(2).empty()) {
      const Value& b = floats(node, 2, 1);
      if (b.shape[0] != l.out_channels)
        fail(node,
             "has a bias of " + std::to_string(b.shape[0]) + " for " + std::to_string(l.out_channels) + " channels");
      l.bias = b.engine_name;
    }
    const std::int64_t channels = l.out_channels;
    emit(node, std::move(l), channels);
  }

  void batch_norm(const onnx::NodeProto& node) {
    only_attributes(node, {"epsilon", "momentum", "training_mode", "spatial"});
    if (int_attribute(node, "training_mode", 0) != 0) fail(node, "is in training mode; export the model in eval mode");
    if (int_attribute(node, "spatial", 1) != 1) fail(node, "normalises per element (spatial 0), not per channel");
    float eps = 1e-5f;
    if (const onnx::AttributeProto* a = attribute(node, "epsilon")) eps = a->f();
    if (!(eps > 0.0f && eps < 1.0f)) fail(node, "has epsilon " + std::to_string(eps) + ", outside (0, 1)");
    const Value& x = activation(node, 0);
    LayerSpec l;
    l.op = LayerOp::kBatchNorm;
    l.name = layer_name(node);
    l.inputs = {x.engine_name};
    l.out_channels = x.channels;
    std::string* names[4] = {&l.gamma, &l.beta, &l.mean, &l.var};
    for (int k = 0; k < 4; ++k) {
      const Value& p = floats(node, k + 1, 1);
      if (p.shape[0] != x.channels)
        fail(node, "has " + std::to_string(p.shape[0]) + " values in input " + std::to_string(k + 1) + " for " +
                       std::to_string(x.channels) + " channels");
      *names[k] = p.engine_name;
    }
    l.eps = eps;
    emit(node, std::move(l), x.channels);
  }

  void elementwise(const onnx::NodeProto& node) {
    LayerSpec l;
    std::int64_t channels = 0;
    if (node.op_type() == "Concat") {
      only_attributes(node, {"axis"});
      const std::int64_t axis = int_attribute(node, "axis", 0);
      const bool all_integers =
          node.input_size() > 0 && std::all_of(node.input().begin(), node.input().end(), [&](const std::string& in) {
            return lookup(in, "node '" + node.name() + "'").kind == Value::Kind::kIntegers;
          });
      if (all_integers) return concat_integers(node, axis);
      l.name = layer_name(node);
      if (axis != 1 && axis != -3)
        fail(node, "concatenates along axis " + std::to_string(axis) + "; the engine concatenates channels (axis 1)");
      l.op = LayerOp::kConcat;
      for (int k = 0; k < node.input_size(); ++k) {
        const Value& v = activation(node, k);
        l.inputs.push_back(v.engine_name);
        channels += v.channels;
      }
      if (l.inputs.empty()) fail(node, "has no inputs");
    } else {
      only_attributes(node, {});
      l.name = layer_name(node);
      l.op = node.op_type() == "Add" ? LayerOp::kAdd : LayerOp::kRelu;
      const int arity = l.op == LayerOp::kAdd ? 2 : 1;
      if (node.input_size() != arity)
        fail(node, "has " + std::to_string(node.input_size()) + " inputs, expected " + std::to_string(arity));
      for (int k = 0; k < arity; ++k) l.inputs.push_back(activation(node, k).engine_name);
      channels = activation(node, 0).channels;
      if (arity == 2 && activation(node, 1).channels != channels)
        fail(node, "adds values of " + std::to_string(channels) + " and " +
                       std::to_string(activation(node, 1).channels) + " channels; the engine does not broadcast");
    }
    emit(node, std::move(l), channels);
  }

  // --- shape arithmetic, evaluated here ---

  void constant_node(const onnx::NodeProto& node) {
    if (node.attribute_size() != 1) fail(node, "must have exactly one attribute");
    const onnx::AttributeProto& a = node.attribute(0);
    Value v;
    if (a.name() == "value" && a.type() == onnx::AttributeProto::TENSOR) {
      onnx::TensorProto t = a.t();
      t.set_name(node.output(0));
      v = constant(t, "node '" + node.name() + "' (op Constant)");
    } else if (a.name() == "value_int" && a.type() == onnx::AttributeProto::INT) {
      v.kind = Value::Kind::kIntegers;
      v.scalar = true;
      v.integers = {{a.i(), "", -1}};
    } else if (a.name() == "value_ints" && a.type() == onnx::AttributeProto::INTS) {
      v.kind = Value::Kind::kIntegers;
      for (std::int64_t x : a.ints()) v.integers.push_back({x, "", -1});
    } else {
      fail(node, "has the attribute '" + a.name() + "'; the engine reads tensor and integer constants");
    }
    define(node.output(0), std::move(v));
  }

  void shape(const onnx::NodeProto& node) {
    only_attributes(node, {"start", "end"});
    const Value& x = activation(node, 0);
    std::vector<Dim> dims = {{0, x.engine_name, 0}, {x.channels, "", -1}, {0, x.engine_name, 2}, {0, x.engine_name, 3}};
    auto clamp = [](std::int64_t i) { return std::clamp<std::int64_t>(i < 0 ? i + 4 : i, 0, 4); };
    const std::int64_t start = clamp(int_attribute(node, "start", 0)), end = clamp(int_attribute(node, "end", 4));
    Value v;
    v.kind = Value::Kind::kIntegers;
    for (std::int64_t i = start; i < end; ++i) v.integers.push_back(dims[static_cast<std::size_t>(i)]);
    define(node.output(0), std::move(v));
  }

  void gather(const onnx::NodeProto& node) {
    only_attributes(node, {"axis"});
    if (int_attribute(node, "axis", 0) != 0) fail(node, "gathers along an axis other than 0 of a shape");
    if (node.input_size() != 2) fail(node, "needs data and indices");
    const Value& data = integers(node, 0);
    const Value& indices = integers(node, 1);
    if (data.scalar) fail(node, "gathers from a scalar");
    Value v;
    v.kind = Value::Kind::kIntegers;
    v.scalar = indices.scalar;
    const auto n = static_cast<std::int64_t>(data.integers.size());
    for (const Dim& index : indices.integers) {
      if (!index.of.empty()) fail(node, "gathers at an index that depends on the input size");
      const std::int64_t i = index.constant < 0 ? index.constant + n : index.constant;
      if (i < 0 || i >= n) fail(node, "gathers index " + std::to_string(index.constant) + " of " + std::to_string(n));
      v.integers.push_back(data.integers[static_cast<std::size_t>(i)]);
    }
    define(node.output(0), std::move(v));
  }

  void squeeze(const onnx::NodeProto& node, bool unsqueeze) {
    only_attributes(node, {"axes"});
    std::vector<std::int64_t> axes = ints_attribute(node, "axes");
    if (node.input_size() > 1 && !node.input(1).empty())
      for (const Dim& d : integers(node, 1).integers) {
        if (!d.of.empty()) fail(node, "has axes that depend on the input size");
        axes.push_back(d.constant);
      }
    Value v = integers(node, 0);
    const bool only_axis_zero = axes.empty() || (axes.size() == 1 && (axes[0] == 0 || axes[0] == -1));
    if (unsqueeze ? !(v.scalar && only_axis_zero && !axes.empty())
                  : (v.scalar || v.integers.size() != 1 || !only_axis_zero))
      fail(node, "reshapes a shape vector in a way other than between a scalar and one element");
    v.scalar = !unsqueeze;
    define(node.output(0), std::move(v));
  }

  void concat_integers(const onnx::NodeProto& node, std::int64_t axis) {
    if (axis != 0 && axis != -1) fail(node, "concatenates shape vectors along axis " + std::to_string(axis));
    Value v;
    v.kind = Value::Kind::kIntegers;
    for (int k = 0; k < node.input_size(); ++k) {
      const Value& part = integers(node, k);
      if (part.scalar) fail(node, "concatenates a scalar");
      v.integers.insert(v.integers.end(), part.integers.begin(), part.integers.end());
    }
    define(node.output(0), std::move(v));
  }

  void cast(const onnx::NodeProto& node) {
    only_attributes(node, {"to"});
    const Value& v = lookup(node.input(0), "node '" + node.name() + "'");
    const std::int64_t to = int_attribute(node, "to", 0);
    const bool keeps = v.kind == Value::Kind::kIntegers
                           ? to == onnx::TensorProto::INT64 || to == onnx::TensorProto::INT32
                           : to == onnx::TensorProto::FLOAT;
    if (!keeps)
      fail(node, "casts to data type " + std::to_string(to) + ", which would change what the engine computes");
    define(node.output(0), v);
  }

  // Slice over height and width from 0 is the crop the up-sampling path needs; over the batch and
  // the channels it may only keep everything.
  void slice(const onnx::NodeProto& node) {
    const Value& x = activation(node, 0);
    std::vector<Dim> starts, ends, axes, steps;
    auto constants = [](const std::vector<std::int64_t>& list) {
      std::vector<Dim> dims;
      for (std::int64_t v : list) dims.push_back({v, "", -1});
      return dims;
    };
    if (node.input_size() >= 3) {
      only_attributes(node, {});
      starts = integers(node, 1).integers;
      ends = integers(node, 2).integers;
      if (node.input_size() > 3 && !node.input(3).empty()) axes = integers(node, 3).integers;
      if (node.input_size() > 4 && !node.input(4).empty()) steps = integers(node, 4).integers;
    } else {
      only_attributes(node, {"starts", "ends", "axes"});
      starts = constants(ints_attribute(node, "starts"));
      ends = constants(ints_attribute(node, "ends"));
      axes = constants(ints_attribute(node, "axes"));
    }
    if (axes.empty())
      for (std::size_t i = 0; i < starts.size(); ++i) axes.push_back({static_cast<std::int64_t>(i), "", -1});
    if (starts.size() != ends.size() || axes.size() != starts.size() ||
        (!steps.empty() && steps.size() != starts.size()))
      fail(node, "has starts, ends, axes and steps of different lengths");
    model_io::CropExtent extent[2];
    bool crops = false;
    for (std::size_t i = 0; i < axes.size(); ++i) {
      if (!axes[i].of.empty() || !starts[i].of.empty() || (!steps.empty() && !steps[i].of.empty()))
        fail(node, "has an axis, start or step that depends on the input size");
      const std::int64_t axis = axes[i].constant < 0 ? axes[i].constant + 4 : axes[i].constant;
      if (axis < 0 || axis > 3) fail(node, "slices axis " + std::to_string(axes[i].constant) + " of a rank-4 value");
      if (starts[i].constant != 0 || (!steps.empty() && steps[i].constant != 1))
        fail(node, "slices axis " + std::to_string(axis) + " from " + std::to_string(starts[i].constant) +
                       " or with a step other than 1; the engine crops from 0");
      const Dim& end = ends[i];
      const bool whole_constant = end.of.empty() && end.constant >= INT32_MAX;
      if (axis < 2) {
        const bool keeps_all =
            whole_constant || (end.of.empty() && axis == 1 && end.constant >= x.channels) ||
            (!end.of.empty() && end.axis == axis && (axis == 0 || channels_.at(end.of) >= x.channels));
        if (!keeps_all)
          fail(node, "slices the " + std::string(axis == 0 ? "batch" : "channel") + " axis, which the engine does not");
        continue;
      }
      model_io::CropExtent& e = extent[axis - 2];
      if (!end.of.empty()) {
        if (end.axis != axis) fail(node, "crops axis " + std::to_string(axis) + " to the extent of another axis");
        e.like = end.of;
      } else if (end.constant < 0) {
        fail(node, "has the negative end " + std::to_string(end.constant) + "; the engine crops to a count from 0");
      } else if (!whole_constant) {
        e.limit = end.constant;
      }
      crops = true;
    }
    if (!crops) return define(node.output(0), x);
    LayerSpec l;
    l.op = LayerOp::kCrop;
    l.name = layer_name(node);
    l.inputs = {x.engine_name};
    l.height = extent[0];
    l.width = extent[1];
    emit(node, std::move(l), x.channels);
  }

  // The layers the output depends on, in order: what an exporter left dangling is not computed.
  std::vector<LayerSpec> live_layers(const std::string& output) const {
    std::set<std::string> needed = {output};
    std::vector<bool> keep(layers_.size(), false);
    for (std::size_t i = layers_.size(); i-- > 0;) {
      const LayerSpec& l = layers_[i];
      if (!needed.count(l.name)) continue;
      keep[i] = true;
      for (const std::string& in : l.inputs) needed.insert(in);
      for (const std::string* like : {&l.height.like, &l.width.like})
        if (!like->empty()) needed.insert(*like);
    }
    std::vector<LayerSpec> live;
    for (std::size_t i = 0; i < layers_.size(); ++i)
      if (keep[i]) live.push_back(layers_[i]);
    return live;
  }

  std::string source_, folder_;
  std::unordered_map<std::string, Value> values_;
  std::unordered_map<std::string, std::int64_t> channels_;  // of each engine value, by its name
  std::map<std::string, ImportedParameter> parameters_;
  std::vector<LayerSpec> layers_;
  std::set<std::string> used_names_;
  std::string layers_input_;
};

}  // namespace

bool onnx_import_available() { return true; }

OnnxImport import_onnx(const std::uint8_t* bytes, std::size_t size, const std::string& source,
                       const std::string& external_data_folder) {
  if (size > static_cast<std::size_t>(INT_MAX))
    throw FormatError(source + ": is " + std::to_string(size) +
                      " bytes, beyond protobuf's 2 GiB; store the weights as external data");
  onnx::ModelProto model;
  if (!model.ParseFromArray(bytes, static_cast<int>(size)))
    throw FormatError(source + ": is not an ONNX model (its protobuf does not parse as a ModelProto)");
  if (!model.has_graph()) throw FormatError(source + ": is an ONNX model without a graph");
  return Importer(source, external_data_folder).run(model);
}

OnnxImport read_onnx(const std::string& path) {
  const std::vector<std::uint8_t> bytes = model_io::read_file_bytes(path, std::uint64_t{INT_MAX});
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  return import_onnx(bytes.data(), bytes.size(), path, folder.empty() ? "." : folder.string());
}

}  // namespace lasernet::convert
