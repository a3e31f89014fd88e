#pragma once
// Post-training calibration for the int8 plan: the fp32 network runs over calibration inputs,
// every value that int8 quantizes is observed, and each channel of it (or the whole tensor) gets
// a scale chosen by a stated method from the distribution of its magnitudes. The scales go into the weight file
// (model_io::ActivationScale records) and the engine reads them when it loads at int8.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "lasernet/engine/network.h"
#include "lasernet/model_io/weight_file.h"

namespace lasernet::engine {

// How a value's clipping threshold T (scale = T / 255 for u8, T / 127 for s8) is chosen from the
// magnitudes observed:
//   max         the largest magnitude: nothing clips, small values get the coarsest steps;
//   percentile  the given percentile of all magnitudes (zeros included), rounded up to the
//               histogram's resolution: the rare largest values clip;
//   mse         the threshold minimising the mean squared quantization error over the observed
//               distribution: rounding error (step^2 / 12, or x^2 for values that round to 0)
//               below T, clipping error (x - T)^2 above it.
enum class ScaleMethod { kMax, kPercentile, kMse };

const char* scale_method_name(ScaleMethod method);
// "max", "percentile", "mse"; throws std::invalid_argument naming the text otherwise.
ScaleMethod parse_scale_method(const std::string& text);

// One scale per channel (the int8 plan folds an input channel's scale into the weights, so a
// convolution costs the same either way) or one per tensor, the same for every channel.
enum class ScaleGranularity { kChannel, kTensor };

const char* scale_granularity_name(ScaleGranularity granularity);
// "channel", "tensor"; throws std::invalid_argument naming the text otherwise.
ScaleGranularity parse_scale_granularity(const std::string& text);

struct CalibrationOptions {
  ScaleMethod method = ScaleMethod::kMse;
  double percentile = 99.99;  // for kPercentile, in (0, 100]
  ScaleGranularity granularity = ScaleGranularity::kChannel;
};

// Magnitudes in logarithmic bins: 16 per octave (each 4.4% wide) from 2^-32 to 2^32, and zeros
// counted on their own, so a value of any range is summarised in fixed memory (8 KiB) without a
// first pass for its maximum.
class MagnitudeHistogram {
 public:
  static constexpr int kBinsPerOctave = 16;
  static constexpr int kLowestOctave = -32;
  static constexpr int kOctaves = 64;
  static constexpr int kBins = kBinsPerOctave * kOctaves;

  void add(float value);
  void merge(const MagnitudeHistogram& other);
  std::uint64_t count() const { return count_; }
  float largest() const { return largest_; }
  // The threshold `options` chooses for a type with `levels` steps above zero (255 or 127); 0
  // for a histogram of zeros only.
  double threshold(const CalibrationOptions& options, int levels) const;

  static double bin_low(int bin);
  static double bin_high(int bin) { return bin_low(bin + 1); }

 private:
  std::array<std::uint64_t, kBins> bins_{};
  std::uint64_t zeros_ = 0, count_ = 0;
  float largest_ = 0.0f;
};

// Observes a prepared fp32 Network's quantizable values over the calibration inputs given to
// observe(), then chooses their scales.
class Calibration {
 public:
  explicit Calibration(Network& network);
  // Runs the network on one input ([input_channels, height, width] at the prepared size).
  // Throws std::logic_error unless the network computes in fp32.
  void observe(const float* input, int threads);
  std::int64_t samples() const { return samples_; }
  // One record per quantizable value, with a scale per channel or one for all. Throws
  // std::logic_error before any observe(), and std::invalid_argument for a percentile outside
  // (0, 100]. A channel that was zero in every sample gets its tensor's scale, and a tensor that
  // was zero throughout the scale 1 (any scale represents zeros exactly).
  std::vector<model_io::ActivationScale> scales(const CalibrationOptions& options) const;

 private:
  Network& network_;
  std::vector<QuantizableValue> values_;
  std::vector<std::vector<MagnitudeHistogram>> histograms_;  // per value, per channel
  std::vector<float> output_;
  std::int64_t samples_ = 0;
};

}  // namespace lasernet::engine
