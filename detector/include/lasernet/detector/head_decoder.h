#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/box.h"
#include "lasernet/detector/range_image.h"
#include "lasernet/model_io/model_config.h"

namespace lasernet::detector {

// The head's channel layout (docs/model-config.md): class logits (background first), then for each
// class and each of its components model_io::kValuesPerComponent values, in this order.
enum ComponentValue : std::int64_t { kDx, kDy, kCos, kSin, kLength, kWidth, kLogScale, kWeightLogit };

class HeadLayout {
 public:
  explicit HeadLayout(const std::vector<std::int64_t>& components);
  std::int64_t classes() const { return static_cast<std::int64_t>(components_.size()); }
  std::int64_t components(std::int64_t cls) const { return components_[static_cast<std::size_t>(cls)]; }
  std::int64_t channels() const { return channels_; }
  std::int64_t logit(std::int64_t cls_or_background) const { return cls_or_background; }  // 0 = background
  // First of the channels of component k of class c (c counts from 0, without background).
  std::int64_t component(std::int64_t cls, std::int64_t k) const {
    return first_[static_cast<std::size_t>(cls)] + model_io::kValuesPerComponent * k;
  }

 private:
  std::vector<std::int64_t> components_, first_;
  std::int64_t channels_ = 0;
};

// One mixture component at one point, decoded: centre = (x, y) + R(theta) (dx, dy), heading =
// theta + atan2(sin, cos), theta the point's azimuth; length |l|, width |w| (the sign of a size
// carries no information: the corners of (-l, w) are those of (l, w)); sigma = exp(log_scale)
// is the Laplace scale of each of the 8 corner coordinates.
struct DecodedBox {
  Box box;
  float sigma = 0;
};
DecodedBox decode_component(float x, float y, const float* values);

// At one pixel (`cell` of `cells`) of a [channels, cells] head: the softmax over background and
// classes (classes + 1 values, at most 257), and the softmax over class `cls`'s mixture weights.
void class_probabilities(const HeadLayout& layout, const float* head, std::int64_t cells, std::int64_t cell,
                         float* out);
void mixture_weights(const HeadLayout& layout, const float* head, std::int64_t cells, std::int64_t cell,
                     std::int64_t cls, float* out);

struct Proposal {
  std::int32_t cls = 0;
  std::int32_t cell = 0;
  float score = 0;
  DecodedBox decoded;
  Corners corners{};
};

// Decoded boxes beyond these (metres from the sensor, metres of length or width), or with a
// non-finite value or scale, propose nothing (docs/limits.md).
inline constexpr float kMaxBoxReach = 1e4f;
inline constexpr float kMaxBoxSize = 1e3f;

// A pixel holding a point proposes a box if its most likely object class has at least
// `score_threshold` probability (softmax over background and classes): that class's component
// with the largest mixture weight, unless that box is implausible (kMaxBoxReach, kMaxBoxSize).
// Writes at most rows * columns proposals into `out`, which must have that capacity; returns how many.
std::size_t decode_proposals(const HeadLayout& layout, const float* head, const RangeImage& image, const Point* points,
                             float score_threshold, Proposal* out);

}  // namespace lasernet::detector
