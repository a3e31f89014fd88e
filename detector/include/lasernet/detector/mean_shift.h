#pragma once

#include <cstdint>
#include <vector>

#include "lasernet/detector/detector_config.h"

namespace lasernet::detector {

// Mean shift over box centres in bird's-eye view, as LaserNet does it: the centres fall into square
// bins; each bin starts at the mean of its centres; each iteration moves every bin's mean to
//   m_i <- sum_j K_ij m_j |S_j| / sum_j K_ij |S_j|,  K_ij = exp(-|m_i - m_j|^2 / (dx^2 + dy^2)),
// j over bin i and its 8 neighbouring bins, |S_j| the bin's centre count, dx = dy = bandwidth;
// afterwards neighbouring bins whose means are closer than merge_distance join one cluster
// (transitively). Buffers are sized for `capacity` centres once and shared by every call, whatever
// its settings (one object serves every class); cluster() allocates nothing.
class MeanShift {
 public:
  explicit MeanShift(std::size_t capacity);

  // Writes each centre's cluster id (0 .. clusters - 1, numbered by first appearance) to
  // `cluster_of` and returns the number of clusters. Centres must be finite and within 2^29 bins of
  // the origin, as decode_proposals guarantees (kMaxBoxReach).
  std::size_t cluster(const MeanShiftConfig& config, const float* x, const float* y, std::size_t count,
                      std::int32_t* cluster_of);

  // Final means of the bins of the last call (for tests): bin keys, means and counts.
  std::size_t bins() const { return bin_count_; }
  float bin_mean_x(std::size_t b) const { return mean_x_[b]; }
  float bin_mean_y(std::size_t b) const { return mean_y_[b]; }

 private:
  std::int64_t find_bin(std::int64_t key) const;
  std::int32_t root(std::int32_t b);

  std::vector<std::int64_t> key_of_centre_;
  std::vector<std::int32_t> order_;
  std::vector<std::int64_t> bin_key_;
  std::vector<float> mean_x_, mean_y_, next_x_, next_y_, weight_;
  std::vector<std::int32_t> parent_, bin_of_centre_, label_;
  std::size_t bin_count_ = 0;
};

// The brute-force twin used by tests: the same definition with all pairs of bins compared.
std::size_t mean_shift_reference(const MeanShiftConfig& config, const float* x, const float* y, std::size_t count,
                                 std::int32_t* cluster_of);

// The key of the bin holding (x, y); exposed so tests can build known neighbourhoods.
std::int64_t bin_key(float x, float y, double bin_size);

}  // namespace lasernet::detector
