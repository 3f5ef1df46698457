// CUB radix sort and scan with two-phase temp storage: queried and allocated once at
// capacity, reused every step (no hidden allocations in the hot loop).
#pragma once
#include <stdexcept>

#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>
#include <thrust/iterator/counting_iterator.h>
#include <thrust/iterator/transform_iterator.h>

#include "core/algo/sort_scan.h"
#include "core/exec/cuda_exec.cuh"
#include "core/memory/buffer.h"

namespace sph {

template <>
class RadixSorter<CudaExec> {
 public:
  // The double-buffer form: CUB ping-pongs between the input and output arrays instead
  // of allocating alternates of its own (8 bytes per particle less temporary storage).
  void reserve(size_t capacity) {
    if (capacity <= m_cap) return;
    size_t bytes = 0;
    cub::DoubleBuffer<uint32_t> k(nullptr, nullptr), v(nullptr, nullptr);
    detail::cuda_check(cub::DeviceRadixSort::SortPairs(nullptr, bytes, k, v, int(capacity)), "radix sort size query");
    m_temp.reserve(bytes, "radix sort temp storage");
    m_bytes = bytes;
    m_cap = capacity;
  }
  // Sorted pairs land in keys_out / vals_out; keys_in / vals_in are overwritten. CUB
  // reports on the host which pair of arrays holds the result (it depends on the number
  // of digit passes); when that is the input pair, one device copy moves it.
  void sort_pairs(uint32_t* keys_in, uint32_t* vals_in, uint32_t* keys_out, uint32_t* vals_out, int n, int end_bit) {
    tally_launch("radix sort (CUB)");
    if (detail::replaying()) return;
    size_t bytes = m_bytes;
    cub::DoubleBuffer<uint32_t> k(keys_in, keys_out), v(vals_in, vals_out);
    detail::cuda_check(cub::DeviceRadixSort::SortPairs(m_temp.data(), bytes, k, v, n, 0, end_bit, detail::stream()),
                       "radix sort", std::to_string(n) + " keys, " + std::to_string(end_bit) + " bits");
    auto land = [&](uint32_t* out, const uint32_t* cur) {
      if (cur != out) tally_launch("radix sort result copy");
      if (cur != out)
        detail::cuda_check(cudaMemcpyAsync(out, cur, sizeof(uint32_t) * size_t(n), cudaMemcpyDeviceToDevice,
                                           detail::stream()),
                           "radix sort result copy");
    };
    land(keys_out, k.Current());
    land(vals_out, v.Current());
  }

 private:
  Buffer<unsigned char, CudaExec> m_temp;
  size_t m_bytes = 0, m_cap = 0;
};

template <>
class Scanner<CudaExec> {
 public:
  void reserve(size_t capacity) {
    if (capacity <= m_cap) return;
    size_t bytes = 0;
    detail::cuda_check(cub::DeviceScan::ExclusiveSum(nullptr, bytes, (const int*)nullptr, (int*)nullptr, int(capacity + 1)),
                       "scan size query");
    m_temp.reserve(bytes, "scan temp storage");
    m_bytes = bytes;
    m_cap = capacity;
  }
  void exclusive_sum(const int* in, int* out, int n, int* total) {
    tally_launch(n == 0 ? "memset" : "exclusive scan (CUB)");
    if (detail::replaying()) {
      if (n) tally_launch("scan total");
      return;
    }
    size_t bytes = m_bytes;
    if (n == 0) {
      detail::cuda_check(cudaMemsetAsync(total, 0, sizeof(int), detail::stream()), "scan");  // tallied above
      return;
    }
    detail::cuda_check(cub::DeviceScan::ExclusiveSum(m_temp.data(), bytes, in, out, n, detail::stream()), "exclusive scan");
    // total = out[n-1] + in[n-1], computed on the device
    const int* o = out;
    CudaExec::for_each("scan total", 1, [=] __device__(int) { *total = o[n - 1] + in[n - 1]; });
  }
  // out[i] = f(0) + ... + f(i - 1) for i < n, the values computed by the scan as it reads
  // them (no array of its own, no total): f is a device functor int(int) that must give
  // the same value for the same i wherever it is called (the pass after reads it again).
  template <class F>
  void exclusive_sum_of(const F& f, int* out, int n) {
    if (n) tally_launch("exclusive scan (CUB)");
    if (detail::replaying() || n == 0) return;
    auto in = thrust::make_transform_iterator(thrust::counting_iterator<int>(0), f);
    size_t bytes = 0;
    detail::cuda_check(cub::DeviceScan::ExclusiveSum(nullptr, bytes, in, out, n), "scan size query");
    if (bytes > m_bytes || size_t(n) > m_cap + 1)
      throw std::logic_error("exclusive_sum_of: " + std::to_string(n) + " values need " + std::to_string(bytes) +
                             " bytes of scan storage, " + std::to_string(m_bytes) + " reserved");
    detail::cuda_check(cub::DeviceScan::ExclusiveSum(m_temp.data(), bytes, in, out, n, detail::stream()),
                       "exclusive scan of values");
  }
  // data[i] = sum of the old data[0..i-1], in place (CUB scans in place when the input and
  // output are the same; n <= the reserved capacity + 1).
  void exclusive_sum_in_place(int* data, int n) {
    if (n) tally_launch("exclusive scan (CUB)");
    if (detail::replaying() || n == 0) return;
    size_t bytes = m_bytes;
    detail::cuda_check(cub::DeviceScan::ExclusiveSum(m_temp.data(), bytes, data, data, n, detail::stream()),
                       "exclusive scan in place");
  }

 private:
  Buffer<unsigned char, CudaExec> m_temp;
  size_t m_bytes = 0, m_cap = 0;
};

}  // namespace sph
