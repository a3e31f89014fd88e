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

const char* scale_granularity_name(ScaleGranularity granularity) {
  return granularity == ScaleGranularity::kTensor ? "tensor" : "channel";
}

ScaleGranularity parse_scale_granularity(const std::string& text) {
  if (text == "channel") return ScaleGranularity::kChannel;
  if (text == "tensor") return ScaleGranularity::kTensor;
  throw std::invalid_argument("unknown scale granularity '" + text + "': expected channel or tensor");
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
  // The exponent and the top 4 bits of the mantissa are the octave and the bin within it.
  const int exponent = static_cast<int>(bits >> 23) - 127;
  const int sub = static_cast<int>((bits >> 19) & 15u);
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
  // With running sums of the counts n, n x and n x^2 over the bins, a candidate T with step
  // d = T / levels costs O(1) past a search for the bin of d / 2: values under d / 2 round to 0
  // (error x^2), those up to T are off by d^2 / 12 on average, those above T by (x - T)^2.
  int top = kBins - 1;
  while (top > 0 && bins_[top] == 0) --top;
  std::vector<double> n0(static_cast<std::size_t>(top) + 2, 0.0), n1(n0), n2(n0), centre(n0);
  for (int b = 0; b <= top; ++b) {
    const double x = 0.5 * (bin_low(b) + bin_high(b)), c = static_cast<double>(bins_[b]);
    centre[b] = x;
    n0[b + 1] = n0[b] + c, n1[b + 1] = n1[b] + c * x, n2[b + 1] = n2[b] + c * x * x;
  }
  const double all0 = n0[top + 1], all1 = n1[top + 1], all2 = n2[top + 1];
  double best_threshold = largest, best_error = std::numeric_limits<double>::infinity();
  for (int candidate = 0; candidate <= top; ++candidate) {
    const double t = candidate == top ? largest : bin_high(candidate);
    const double step = t / levels;
    // Bins [0, small) hold values under step / 2, [small, candidate] the rest up to T.
    const int small =
        static_cast<int>(std::lower_bound(centre.begin(), centre.begin() + candidate + 1, 0.5 * step) - centre.begin());
    const double rounded_to_zero = n2[small];
    const double rounded = (n0[candidate + 1] - n0[small]) * step * step / 12.0;
    const double above0 = all0 - n0[candidate + 1], above1 = all1 - n1[candidate + 1],
                 above2 = all2 - n2[candidate + 1];
    const double clipped = above2 - 2.0 * t * above1 + t * t * above0;
    const double error = rounded_to_zero + rounded + clipped;
    if (error < best_error) best_error = error, best_threshold = t;
  }
  return best_threshold;
}

Calibration::Calibration(Network& network) : network_(network), values_(network.quantizable_values()) {
  for (const QuantizableValue& v : values_) histograms_.emplace_back(static_cast<std::size_t>(v.channels));
  output_.resize(static_cast<std::size_t>(network.output_channels() * network.height() * network.width()));
}

void Calibration::observe(const float* input, int threads) {
  network_.run_observed(input, output_.data(), threads, [&](const ObservedValue& o) {
    std::vector<MagnitudeHistogram>& h = histograms_[static_cast<std::size_t>(o.value)];
    if (o.layout == kernels::Layout::kNhwc) {
      for (std::int64_t p = 0; p < o.pixels; ++p)
        for (std::int64_t c = 0; c < o.channels; ++c)
          h[static_cast<std::size_t>(c)].add(o.data[p * o.pixel_stride + c]);
    } else {
      for (std::int64_t c = 0; c < o.channels; ++c)
        for (std::int64_t p = 0; p < o.pixels; ++p) h[static_cast<std::size_t>(c)].add(o.data[c * o.pixels + p]);
    }
  });
  ++samples_;
}

std::vector<model_io::ActivationScale> Calibration::scales(const CalibrationOptions& options) const {
  if (samples_ == 0) throw std::logic_error("calibration: no input observed yet");
  if (options.method == ScaleMethod::kPercentile && !(options.percentile > 0.0 && options.percentile <= 100.0))
    throw std::invalid_argument("calibration: the percentile must be in (0, 100], got " +
                                std::to_string(options.percentile));
  // The threshold's scale; a channel of zeros takes 1, and a threshold beyond fp32 the largest
  // finite scale.
  const auto scale_of = [](double threshold, int levels) {
    if (!(threshold > 0.0)) return 1.0f;
    const double scale = threshold / levels;
    return scale < static_cast<double>(std::numeric_limits<float>::max()) ? static_cast<float>(scale)
                                                                          : std::numeric_limits<float>::max();
  };
  std::vector<model_io::ActivationScale> records;
  for (std::size_t i = 0; i < values_.size(); ++i) {
    const QuantizableValue& v = values_[i];
    const int levels = v.never_negative ? 255 : 127;
    model_io::ActivationScale record{
        v.name, v.never_negative ? model_io::QuantizedType::kU8 : model_io::QuantizedType::kS8, {}};
    MagnitudeHistogram all;
    for (const MagnitudeHistogram& h : histograms_[i]) all.merge(h);
    const float tensor_scale = scale_of(all.threshold(options, levels), levels);
    if (options.granularity == ScaleGranularity::kTensor) {
      record.scales.push_back(tensor_scale);
    } else {
      // A channel that was zero throughout takes the tensor's scale: any scale holds its zeros,
      // but the int8 plan folds input scales into the weights, and an arbitrary large one (1,
      // against the others' 1e-2) would make that channel's weights the largest of every row and
      // round the others' to nothing.
      for (const MagnitudeHistogram& h : histograms_[i]) {
        const double t = h.threshold(options, levels);
        record.scales.push_back(t > 0.0 ? scale_of(t, levels) : tensor_scale);
      }
    }
    records.push_back(std::move(record));
  }
  return records;
}

}  // namespace lasernet::engine
