#pragma once

#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>

namespace lasernet::kernels {

// Floats in one 64-byte line: buffers, workspaces and the slots planned in them start on one.
inline constexpr std::size_t kAlignmentFloats = 16;

inline constexpr std::size_t round_up_to_alignment(std::size_t floats) {
  return (floats + kAlignmentFloats - 1) / kAlignmentFloats * kAlignmentFloats;
}

// A zero-initialised float array whose start is 64-byte aligned (a cache line, and the alignment
// the packed GEMM buffers are loaded with).
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  explicit AlignedBuffer(std::size_t floats) : size_(floats) {
    if (floats == 0) return;
    const std::size_t bytes = round_up_to_alignment(floats) * sizeof(float);
    void* p = std::aligned_alloc(64, bytes);
    if (p == nullptr) throw std::bad_alloc();
    data_.reset(static_cast<float*>(p));
    for (std::size_t i = 0; i < floats; ++i) data_[i] = 0.0f;
  }

  float* data() { return data_.get(); }
  const float* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  float& operator[](std::size_t i) { return data_[i]; }
  const float& operator[](std::size_t i) const { return data_[i]; }

 private:
  struct Free {
    void operator()(float* p) const { std::free(p); }
  };
  std::unique_ptr<float[], Free> data_;
  std::size_t size_ = 0;
};

}  // namespace lasernet::kernels
