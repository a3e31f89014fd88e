#include "lasernet/engine/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace lasernet::engine {

const char* scale_method_name(ScaleMethod method) {
  switch (method) {
    case ScaleMethod::kMax:
      return "max";
    case ScaleMethod::kMse:
      return "mse";
    case ScaleMethod::kPercentile:
      break;
  }
  return "percentile";
}

ScaleMethod parse_scale_method(const std::string& text) {
  if (text == "max") return ScaleMethod::kMax;
  if (text == "percentile") return ScaleMethod::kPercentile;
  if (text == "mse") return ScaleMethod::kMse;
  throw std::invalid_argument("unknown scale method '" + text + "': expected max, percentile or mse");
}

void MagnitudeHistogram::add(float value) {
  std::uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  bits &= 0x7fffffffu;
  ++count_;
  if (bits == 0) {
    ++zeros_;
    return;
  }
  // A NaN has no magnitude to cover; it is counted (it becomes the type's lowest) but binned
  // nowhere. An infinity lands in the top bin.
  if (bits > 0x7f800000u) return;
  float magnitude;
  std::memcpy(&magnitude, &bits, sizeof magnitude);
  largest_ = std::max(largest_, magnitude);
  // The exponent and the top 5 bits of the mantissa are the octave and the bin within it.
  const int exponent = static_cast<int>(bits >> 23) - 127;
  const int sub = static_cast<int>((bits >> 18) & 31u);
  const int bin = (exponent - kLowestOctave) * kBinsPerOctave + sub;
  ++bins_[static_cast<std::size_t>(std::clamp(bin, 0, kBins - 1))];
}

void MagnitudeHistogram::merge(const MagnitudeHistogram& other) {
  for (int b = 0; b < kBins; ++b) bins_[b] += other.bins_[b];
  zeros_ += other.zeros_;
  count_ += other.count_;
  largest_ = std::max(largest_, other.largest_);
}

double MagnitudeHistogram::bin_low(int bin) {
  const int octave = bin / kBinsPerOctave, sub = bin % kBinsPerOctave;
  return std::ldexp(1.0 + static_cast<double>(sub) / kBinsPerOctave, octave + kLowestOctave);
}

double MagnitudeHistogram::threshold(const CalibrationOptions& options, int levels) const {
  if (largest_ <= 0.0f) return 0.0;
  const double largest = largest_;
  if (options.method == ScaleMethod::kMax) return largest;
  if (options.method == ScaleMethod::kPercentile) {
    const double wanted = options.percentile / 100.0 * static_cast<double>(count_);
    double seen = static_cast<double>(zeros_);
    for (int b = 0; b < kBins; ++b) {
      seen += static_cast<double>(bins_[b]);
      if (seen >= wanted && bins_[b] > 0) return std::min(bin_high(b), largest);
    }
    return largest;
  }
  // MSE: each bin's values stand at its centre; every bin edge up to the largest is a candidate.
  int top = kBins - 1;
  while (top > 0 && bins_[top] == 0) --top;
  double best_threshold = largest, best_error = std::numeric_limits<double>::infinity();
  for (int candidate = 0; candidate <= top; ++candidate) {
    const double t = candidate == top ? largest : bin_high(candidate);
    const double step = t / levels;
    double error = 0.0;
    for (int b = 0; b <= top; ++b) {
      if (bins_[b] == 0) continue;
      const double x = 0.5 * (bin_low(b) + bin_high(b));
      double e;
      if (x > t) {
        e = (x - t) * (x - t);
      } else if (x < 0.5 * step) {
        e = x * x;
      } else {
        e = step * step / 12.0;
      }
      error += static_cast<double>(bins_[b]) * e;
    }
    if (error < best_error) best_error = error, best_threshold = t;
  }
  return best_threshold;
}

Calibration::Calibration(Network& network) : network_(network), values_(network.quantizable_values()) {
  int groups = 0;
  for (const QuantizableValue& v : values_) groups = std::max(groups, v.group + 1);
  groups_.resize(static_cast<std::size_t>(groups));
  output_.resize(static_cast<std::size_t>(network.output_channels() * network.height() * network.width()));
}

void Calibration::observe(const float* input, int threads) {
  network_.run_observed(input, output_.data(), threads, [&](const ObservedValue& o) {
    MagnitudeHistogram& h = groups_[static_cast<std::size_t>(values_[static_cast<std::size_t>(o.value)].group)];
    if (o.layout == kernels::Layout::kNhwc) {
      for (std::int64_t p = 0; p < o.pixels; ++p)
        for (std::int64_t c = 0; c < o.channels; ++c) h.add(o.data[p * o.pixel_stride + c]);
    } else {
      for (std::int64_t i = 0; i < o.channels * o.pixels; ++i) h.add(o.data[i]);
    }
  });
  ++samples_;
}

std::vector<model_io::ActivationScale> Calibration::scales(const CalibrationOptions& options) const {
  if (samples_ == 0) throw std::logic_error("calibration: no input observed yet");
  if (options.method == ScaleMethod::kPercentile && !(options.percentile > 0.0 && options.percentile <= 100.0))
    throw std::invalid_argument("calibration: the percentile must be in (0, 100], got " +
                                std::to_string(options.percentile));
  std::vector<model_io::ActivationScale> records;
  for (const QuantizableValue& v : values_) {
    // A group's values share storage and so a type: u8 only if every one of them is non-negative.
    bool group_never_negative = true;
    for (const QuantizableValue& w : values_)
      if (w.group == v.group) group_never_negative = group_never_negative && w.never_negative;
    const int levels = group_never_negative ? 255 : 127;
    const double t = groups_[static_cast<std::size_t>(v.group)].threshold(options, levels);
    const float scale = t > 0.0 ? static_cast<float>(t / levels) : 1.0f;
    records.push_back({v.name, group_never_negative ? model_io::QuantizedType::kU8 : model_io::QuantizedType::kS8,
                       std::isfinite(scale) && scale > 0.0f ? scale : std::numeric_limits<float>::max()});
  }
  return records;
}

}  // namespace lasernet::engine
