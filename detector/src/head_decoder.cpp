#include "lasernet/detector/head_decoder.h"

#include <algorithm>
#include <cmath>

namespace lasernet::detector {

HeadLayout::HeadLayout(const std::vector<std::int64_t>& components) : components_(components) {
  std::int64_t next = classes() + 1;
  for (std::int64_t k : components_) {
    first_.push_back(next);
    next += model_io::kValuesPerComponent * k;
  }
  channels_ = next;
}

DecodedBox decode_component(float x, float y, const float* v) {
  const float theta = std::atan2(y, x);
  const float c = std::cos(theta), s = std::sin(theta);
  DecodedBox d;
  d.box.center_x = x + c * v[kDx] - s * v[kDy];
  d.box.center_y = y + s * v[kDx] + c * v[kDy];
  d.box.heading = theta + std::atan2(v[kSin], v[kCos]);
  d.box.length = std::fabs(v[kLength]);
  d.box.width = std::fabs(v[kWidth]);
  d.sigma = std::exp(v[kLogScale]);
  return d;
}

namespace {

// A box the network could only give for inputs far outside anything it was trained on (a
// finite but enormous intensity, say): non-finite, centred beyond kMaxBoxReach or larger than
// kMaxBoxSize. Clustering it would mean binning a centre 1e30 m away, so it proposes nothing.
bool plausible(const DecodedBox& d) {
  const Box& b = d.box;
  return std::fabs(b.center_x) <= kMaxBoxReach && std::fabs(b.center_y) <= kMaxBoxReach && std::isfinite(b.heading) &&
         b.length <= kMaxBoxSize && b.width <= kMaxBoxSize && std::isfinite(d.sigma) && d.sigma > 0.0f;
}

void softmax(const float* head, std::int64_t cells, std::int64_t cell, std::int64_t first, std::int64_t stride,
             std::int64_t count, float* out) {
  // Stable: exponentials of the differences to the largest logit.
  float top = head[first * cells + cell];
  for (std::int64_t i = 1; i < count; ++i) top = std::max(top, head[(first + i * stride) * cells + cell]);
  float total = 0.0f;
  for (std::int64_t i = 0; i < count; ++i) total += out[i] = std::exp(head[(first + i * stride) * cells + cell] - top);
  for (std::int64_t i = 0; i < count; ++i) out[i] /= total;
}

}  // namespace

void class_probabilities(const HeadLayout& layout, const float* head, std::int64_t cells, std::int64_t cell,
                         float* out) {
  softmax(head, cells, cell, 0, 1, layout.classes() + 1, out);
}

void mixture_weights(const HeadLayout& layout, const float* head, std::int64_t cells, std::int64_t cell,
                     std::int64_t cls, float* out) {
  softmax(head, cells, cell, layout.component(cls, 0) + kWeightLogit, model_io::kValuesPerComponent,
          layout.components(cls), out);
}

std::size_t decode_proposals(const HeadLayout& layout, const float* head, const RangeImage& image, const Point* points,
                             float score_threshold, Proposal* out) {
  const std::int64_t cells = image.config().rows * image.config().columns;
  const std::int32_t* cell_points = image.cell_points();
  float probabilities[257];
  std::size_t n = 0;
  for (std::int64_t cell = 0; cell < cells; ++cell) {
    const std::int32_t index = cell_points[cell];
    if (index < 0) continue;
    class_probabilities(layout, head, cells, cell, probabilities);
    std::int64_t best_class = 0;
    for (std::int64_t c = 1; c < layout.classes(); ++c)
      if (probabilities[c + 1] > probabilities[best_class + 1]) best_class = c;
    const float score = probabilities[best_class + 1];
    if (!(score >= score_threshold)) continue;
    // The heaviest component has the largest weight logit; no softmax needed to find it.
    std::int64_t best_k = 0;
    for (std::int64_t k = 1; k < layout.components(best_class); ++k)
      if (head[(layout.component(best_class, k) + kWeightLogit) * cells + cell] >
          head[(layout.component(best_class, best_k) + kWeightLogit) * cells + cell])
        best_k = k;
    float values[model_io::kValuesPerComponent];
    for (std::int64_t v = 0; v < model_io::kValuesPerComponent; ++v)
      values[v] = head[(layout.component(best_class, best_k) + v) * cells + cell];
    const Point& p = points[index];
    Proposal& prop = out[n++];
    prop.cls = static_cast<std::int32_t>(best_class);
    prop.cell = static_cast<std::int32_t>(cell);
    prop.score = score;
    prop.decoded = decode_component(p.x, p.y, values);
    if (!plausible(prop.decoded)) {
      --n;
      continue;
    }
    prop.corners = box_corners(prop.decoded.box);
  }
  return n;
}

}  // namespace lasernet::detector
