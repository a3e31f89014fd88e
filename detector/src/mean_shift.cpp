#include "lasernet/detector/mean_shift.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace lasernet::detector {
namespace {

// Bin coordinates are offset so that both fit in 32 bits of one key at any sane range.
constexpr std::int64_t kBias = std::int64_t{1} << 30;

std::int64_t pack(std::int64_t bx, std::int64_t by) { return ((bx + kBias) << 32) | (by + kBias); }
std::int64_t key_x(std::int64_t key) { return (key >> 32) - kBias; }
std::int64_t key_y(std::int64_t key) { return (key & 0xFFFFFFFF) - kBias; }

}  // namespace

std::int64_t bin_key(float x, float y, double bin_size) {
  return pack(static_cast<std::int64_t>(std::floor(x / bin_size)), static_cast<std::int64_t>(std::floor(y / bin_size)));
}

MeanShift::MeanShift(std::size_t capacity)
    : key_of_centre_(capacity),
      order_(capacity),
      bin_key_(capacity),
      mean_x_(capacity),
      mean_y_(capacity),
      next_x_(capacity),
      next_y_(capacity),
      weight_(capacity),
      parent_(capacity),
      bin_of_centre_(capacity),
      label_(capacity) {}

std::int64_t MeanShift::find_bin(std::int64_t key) const {
  const auto begin = bin_key_.begin(), end = begin + static_cast<std::ptrdiff_t>(bin_count_);
  const auto it = std::lower_bound(begin, end, key);
  return it != end && *it == key ? it - begin : -1;
}

std::int32_t MeanShift::root(std::int32_t b) {
  while (parent_[b] != b) {
    parent_[b] = parent_[parent_[b]];
    b = parent_[b];
  }
  return b;
}

std::size_t MeanShift::cluster(const MeanShiftConfig& config, const float* x, const float* y, std::size_t count,
                               std::int32_t* cluster_of) {
  if (count > key_of_centre_.size()) count = key_of_centre_.size();
  for (std::size_t i = 0; i < count; ++i) key_of_centre_[i] = bin_key(x[i], y[i], config.bin_size);
  std::iota(order_.begin(), order_.begin() + static_cast<std::ptrdiff_t>(count), 0);
  std::sort(order_.begin(), order_.begin() + static_cast<std::ptrdiff_t>(count), [&](std::int32_t a, std::int32_t b) {
    return key_of_centre_[a] != key_of_centre_[b] ? key_of_centre_[a] < key_of_centre_[b] : a < b;
  });
  bin_count_ = 0;
  for (std::size_t r = 0; r < count; ++r) {
    const std::int32_t i = order_[r];
    if (bin_count_ == 0 || bin_key_[bin_count_ - 1] != key_of_centre_[i]) {
      bin_key_[bin_count_] = key_of_centre_[i];
      mean_x_[bin_count_] = mean_y_[bin_count_] = weight_[bin_count_] = 0.0f;
      ++bin_count_;
    }
    const std::size_t b = bin_count_ - 1;
    mean_x_[b] += x[i];
    mean_y_[b] += y[i];
    weight_[b] += 1.0f;
    bin_of_centre_[i] = static_cast<std::int32_t>(b);
  }
  for (std::size_t b = 0; b < bin_count_; ++b) {
    mean_x_[b] /= weight_[b];
    mean_y_[b] /= weight_[b];
  }
  const double denominator = 2.0 * config.bandwidth * config.bandwidth;
  for (int iteration = 0; iteration < config.iterations; ++iteration) {
    for (std::size_t b = 0; b < bin_count_; ++b) {
      const std::int64_t bx = key_x(bin_key_[b]), by = key_y(bin_key_[b]);
      double sx = 0, sy = 0, sw = 0;
      for (std::int64_t dx = -1; dx <= 1; ++dx)
        for (std::int64_t dy = -1; dy <= 1; ++dy) {
          const std::int64_t j = find_bin(pack(bx + dx, by + dy));
          if (j < 0) continue;
          const double ex = mean_x_[b] - mean_x_[j], ey = mean_y_[b] - mean_y_[j];
          const double k = std::exp(-(ex * ex + ey * ey) / denominator) * weight_[j];
          sx += k * mean_x_[j];
          sy += k * mean_y_[j];
          sw += k;
        }
      next_x_[b] = static_cast<float>(sx / sw);
      next_y_[b] = static_cast<float>(sy / sw);
    }
    std::swap(mean_x_, next_x_);
    std::swap(mean_y_, next_y_);
  }
  for (std::size_t b = 0; b < bin_count_; ++b) parent_[b] = static_cast<std::int32_t>(b);
  const double merge2 = config.merge_distance * config.merge_distance;
  for (std::size_t b = 0; b < bin_count_; ++b) {
    const std::int64_t bx = key_x(bin_key_[b]), by = key_y(bin_key_[b]);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const std::int64_t j = find_bin(pack(bx + dx, by + dy));
        if (j < 0 || j == static_cast<std::int64_t>(b)) continue;
        const double ex = mean_x_[b] - mean_x_[j], ey = mean_y_[b] - mean_y_[j];
        if (ex * ex + ey * ey < merge2) {
          const std::int32_t ra = root(static_cast<std::int32_t>(b)), rb = root(static_cast<std::int32_t>(j));
          parent_[std::max(ra, rb)] = std::min(ra, rb);
        }
      }
  }
  // Clusters numbered in the order their first centre appears in the input.
  std::fill(label_.begin(), label_.begin() + static_cast<std::ptrdiff_t>(bin_count_), -1);
  std::int32_t clusters = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const std::int32_t r = root(bin_of_centre_[i]);
    if (label_[r] < 0) label_[r] = clusters++;
    cluster_of[i] = label_[r];
  }
  return static_cast<std::size_t>(clusters);
}

std::size_t mean_shift_reference(const MeanShiftConfig& config, const float* x, const float* y, std::size_t count,
                                 std::int32_t* cluster_of) {
  struct Bin {
    std::int64_t bx, by;
    double mx = 0, my = 0, n = 0;
  };
  std::vector<Bin> bins;
  std::vector<std::size_t> bin_of(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::int64_t bx = static_cast<std::int64_t>(std::floor(x[i] / config.bin_size));
    const std::int64_t by = static_cast<std::int64_t>(std::floor(y[i] / config.bin_size));
    std::size_t b = 0;
    while (b < bins.size() && (bins[b].bx != bx || bins[b].by != by)) ++b;
    if (b == bins.size()) bins.push_back({bx, by});
    bins[b].mx += x[i];
    bins[b].my += y[i];
    bins[b].n += 1;
    bin_of[i] = b;
  }
  for (Bin& b : bins) {
    b.mx = static_cast<float>(b.mx / b.n);
    b.my = static_cast<float>(b.my / b.n);
  }
  auto neighbours = [&](const Bin& a, const Bin& b) {
    return std::abs(a.bx - b.bx) <= 1 && std::abs(a.by - b.by) <= 1;
  };
  const double denominator = 2.0 * config.bandwidth * config.bandwidth;
  for (int iteration = 0; iteration < config.iterations; ++iteration) {
    std::vector<Bin> next = bins;
    for (std::size_t i = 0; i < bins.size(); ++i) {
      double sx = 0, sy = 0, sw = 0;
      for (const Bin& j : bins) {
        if (!neighbours(bins[i], j)) continue;
        const double ex = bins[i].mx - j.mx, ey = bins[i].my - j.my;
        const double k = std::exp(-(ex * ex + ey * ey) / denominator) * j.n;
        sx += k * j.mx;
        sy += k * j.my;
        sw += k;
      }
      next[i].mx = static_cast<float>(sx / sw);
      next[i].my = static_cast<float>(sy / sw);
    }
    bins = next;
  }
  std::vector<std::size_t> group(bins.size());
  std::iota(group.begin(), group.end(), 0);
  // Relabel until stable: every pair of close neighbours ends with the smaller label.
  for (bool changed = true; changed;) {
    changed = false;
    for (std::size_t i = 0; i < bins.size(); ++i)
      for (std::size_t j = 0; j < bins.size(); ++j) {
        const double ex = bins[i].mx - bins[j].mx, ey = bins[i].my - bins[j].my;
        if (i != j && neighbours(bins[i], bins[j]) &&
            ex * ex + ey * ey < config.merge_distance * config.merge_distance && group[j] > group[i]) {
          group[j] = group[i];
          changed = true;
        }
      }
  }
  std::vector<std::int32_t> label(bins.size(), -1);
  std::int32_t clusters = 0;
  for (std::size_t i = 0; i < count; ++i) {
    std::size_t g = group[bin_of[i]];
    if (label[g] < 0) label[g] = clusters++;
    cluster_of[i] = label[g];
  }
  return static_cast<std::size_t>(clusters);
}

}  // namespace lasernet::detector
