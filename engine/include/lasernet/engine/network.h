#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "lasernet/kernels/conv_implementations.h"
#include "lasernet/model_io/model_config.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::engine {

// The activation layout the convolutions are chosen in. Auto takes each layer's first usable
// implementation (NHWC batch-reduce GEMM where AVX2, AVX-512 or NEON runs, the NCHW GEMM otherwise);
// the others restrict the choice, for tests and for comparing the two.
enum class LayoutChoice { kAuto, kNchw, kNhwc };

// What the convolutions compute in. fp32: everything fp32. bf16: activations between layers and
// weights (packed at load) bf16, rounded to nearest even, products accumulated in fp32, the head's
// output fp32; it needs AVX512-BF16 (vdpbf16ps) on x86-64, FEAT_BF16 (BFMMLA) on AArch64, and
// load() refuses it by name on a CPU without
// (or with the feature withheld by LASERNET_ISA / LASERNET_ISA_MASK). int8: post-training
// quantization with the activation scales the weight file records (lasernet-quantize writes
// them): every convolution whose input is never negative (all but the first layer's, which read
// the raw range image and stay fp32) reads u8 activations and s8 weights quantized per output
// channel at load, accumulates in s32 (vpdpbusd, AVX512-VNNI; SDOT, FEAT_DotProd on AArch64) and
// writes u8 after a ReLU, s8 otherwise, the head fp32. load() refuses it by name without that
// feature or without scales.
enum class Precision { kFp32, kBf16, kInt8 };

// "fp32", "bf16", "int8".
const char* precision_name(Precision precision);
// Parses a precision name; throws std::invalid_argument naming the text and the choices otherwise.
Precision parse_precision(const std::string& text);
// The element type the convolutions' activations take at that precision (int8: u8).
kernels::DType activation_dtype(Precision precision);

// Which load-time rewrites to apply. All on is the production setting; turning them off runs the
// graph node by node, which tests use to check the rewrites change nothing but speed and memory.
struct GraphOptions {
  bool fold_batch_norm = true;
  bool fuse_epilogue = true;    // residual add and ReLU into the convolution
  bool concat_in_place = true;  // producers write straight into their concatenation slice
  LayoutChoice layout = LayoutChoice::kAuto;
  Precision precision = Precision::kFp32;
  // prepare() refuses a plan whose activations and workspace need more bytes than this, before
  // allocating them; 0 means this machine's physical memory.
  std::size_t max_memory_bytes = 0;
};

// The most threads prepare() takes: far above any vehicle computer's cores, and low enough that a
// typo (--threads 1000000) is refused by name rather than failing inside OpenMP.
inline constexpr int kMaxThreads = 256;

struct MemoryReport {
  std::size_t arena_bytes = 0;             // peak activation memory: one arena, offsets by liveness
  std::size_t sum_intermediate_bytes = 0;  // every intermediate tensor in a buffer of its own
  std::size_t workspace_bytes = 0;         // GEMM packing and col2im scratch, shared by all layers
  std::size_t weight_bytes = 0;            // the mapped file plus folded copies
};

// One convolution of the prepared network, as its step runs it.
struct ConvolutionStep {
  std::string name;
  kernels::ConvLayer layer;
  bool residual = false;  // a fused residual add
  bool relu = false;
  const kernels::ConvImplementation* implementation = nullptr;
};

// The time of one step of a profiled run.
struct StepProfile {
  std::string description;  // as describe_steps() gives it
  std::int64_t macs = 0;    // 0 for steps that only move data
  double milliseconds = 0;  // the median over the runs
};

// A value that the int8 plan quantizes (the output of every convolution but the last), named as
// describe_steps() and the weight file's scale records name it.
struct QuantizableValue {
  std::string name;
  bool never_negative = false;  // what a ReLU produced: u8; otherwise s8
  std::int64_t channels = 0;
};

// One value as the step of an fp32 run that writes it left it, for calibration: element (c, p)
// of a pixel p = y * width + x is data[p * pixel_stride + c] in NHWC, data[c * pixels + p] in NCHW.
struct ObservedValue {
  int value = 0;  // index into Network::quantizable_values()
  kernels::Layout layout = kernels::Layout::kNchw;
  std::int64_t channels = 0, pixels = 0, pixel_stride = 0;
  const float* data = nullptr;
};

// A LaserNet network loaded from a .lnw file. load() validates and rewrites the graph; prepare()
// plans and allocates everything for one input size; run() then computes one sample with no heap
// allocation. Not thread-safe: one Network per concurrent caller.
class Network {
 public:
  static Network load(const std::string& path, const GraphOptions& options = {});
  static Network from_weights(model_io::WeightFile weights, const GraphOptions& options = {});
  Network(Network&&) noexcept;
  Network& operator=(Network&&) noexcept;
  ~Network();

  // Plans the arena and workspace for [input_channels, height, width] inputs and up to
  // `max_threads` threads, and starts that many OpenMP threads. Throws std::invalid_argument when a
  // layer cannot take the size, when the size is beyond model_io's kMaxInputHeight x kMaxInputWidth,
  // threads are outside [1, kMaxThreads], or the plan needs more memory than
  // GraphOptions::max_memory_bytes (the message gives both), before allocating anything.
  void prepare(std::int64_t height, std::int64_t width, int max_threads);

  // input: [input_channels, height, width]; output: [output_channels, height, width], both C order.
  // Deterministic for a given thread count. Throws std::logic_error before prepare() and
  // std::invalid_argument for threads outside [1, max_threads].
  void run(const float* input, float* output, int threads);

  const model_io::ModelConfig& config() const;
  std::int64_t input_channels() const;
  std::int64_t output_channels() const;
  std::int64_t height() const;
  std::int64_t width() const;
  MemoryReport memory() const;
  // One line per executed step, with the layout and element type it writes and, for a
  // convolution, the implementation chosen at load ("conv extract_1a.blocks.0.conv1+bn1+relu
  // 64x64x512 nhwc f32 brgemm_f32_6x64_avx512"), for --verbose. The implementations are chosen
  // when the network is loaded, under the ISA limit in force then (kernels::set_isa_limit).
  std::vector<std::string> describe_steps() const;
  // Multiply-accumulates of one run at the prepared size.
  std::int64_t macs() const;
  // Every convolution step at the prepared size, in execution order.
  std::vector<ConvolutionStep> convolution_steps() const;
  // Runs the network `runs` times as run() does, timing every step on its own: the median time
  // of each, in execution order. Allocates for its results; not for the hot path.
  std::vector<StepProfile> profile(const float* input, float* output, int threads, int runs);

  // The values an int8 plan of this graph quantizes; observed by run_observed(). Not for the
  // hot path.
  std::vector<QuantizableValue> quantizable_values() const;
  // Runs the network as run() does and calls `observe` with each quantizable value right after the
  // step that writes it (a concatenation's inputs are observed as they are written into it).
  // Throws std::logic_error unless the network computes in fp32.
  void run_observed(const float* input, float* output, int threads,
                    const std::function<void(const ObservedValue&)>& observe);

 private:
  struct Impl;
  explicit Network(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lasernet::engine
