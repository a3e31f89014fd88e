#include "lasernet/detector/head_decoder.h"

#include <algorithm>
#include <cmath>

namespace lasernet::detector {

HeadLayout::HeadLayout(const std::vector<std::int64_t>& components) : components_(components) {
  std::int64_t next = classes() + 1;
  for (std::int64_t k : components_) {
    first_.push_back(next);
    next += 8 * k;
  }
  channels_ = next;
}

DecodedBox decode_component(float x, float y, const float* v) {
  const float theta = std::atan2(y, x);
  const float c = std::cos(theta), s = std::sin(theta);
  DecodedBox d;
  d.box.center_x = x + c * v[0] - s * v[1];
  d.box.center_y = y + s * v[0] + c * v[1];
  d.box.heading = theta + std::atan2(v[3], v[2]);
  d.box.length = std::fabs(v[4]);
  d.box.width = std::fabs(v[5]);
  d.sigma = std::exp(v[6]);
  return d;
}

std::size_t decode_proposals(const HeadLayout& layout, const float* head, const RangeImage& image, const Point* points,
                             float score_threshold, Proposal* out) {
  const std::int64_t cells = image.config().rows * image.config().columns;
  const std::int32_t* cell_points = image.cell_points();
  std::size_t n = 0;
  for (std::int64_t cell = 0; cell < cells; ++cell) {
    const std::int32_t index = cell_points[cell];
    if (index < 0) continue;
    auto at = [&](std::int64_t channel) { return head[channel * cells + cell]; };
    // Softmax over background and classes, computed stably from the largest logit.
    float top = at(0);
    for (std::int64_t c = 1; c <= layout.classes(); ++c) top = std::max(top, at(c));
    float total = 0.0f, best = -1.0f;
    std::int64_t best_class = 0;
    for (std::int64_t c = 0; c <= layout.classes(); ++c) {
      const float e = std::exp(at(c) - top);
      total += e;
      if (c > 0 && e > best) {
        best = e;
        best_class = c - 1;
      }
    }
    const float score = best / total;
    if (!(score >= score_threshold)) continue;
    std::int64_t best_k = 0;
    for (std::int64_t k = 1; k < layout.components(best_class); ++k)
      if (at(layout.component(best_class, k) + 7) > at(layout.component(best_class, best_k) + 7)) best_k = k;
    float values[8];
    for (int v = 0; v < 8; ++v) values[v] = at(layout.component(best_class, best_k) + v);
    const Point& p = points[index];
    Proposal& prop = out[n++];
    prop.cls = static_cast<std::int32_t>(best_class);
    prop.cell = static_cast<std::int32_t>(cell);
    prop.score = score;
    prop.decoded = decode_component(p.x, p.y, values);
    prop.corners = box_corners(prop.decoded.box);
  }
  return n;
}

}  // namespace lasernet::detector
