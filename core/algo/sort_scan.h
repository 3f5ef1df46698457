// Sort and scan facade (CUB on the GPU, see sort_scan_cuda.cuh; the standard library's
// OpenMP-parallel algorithms on the CPU, submitted through CpuExec so that an emulated
// CUDA graph records them). Storage is sized once at capacity.
#pragma once
#include <parallel/algorithm>
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

#include "core/exec/cpu_exec.h"

namespace sph {

template <class Exec>
class RadixSorter;
template <class Exec>
class Scanner;

// Sorts (key, value) pairs by key, stable (ties keep value order because values are the
// original indices). Results land in keys_out / vals_out; keys_in / vals_in may be
// overwritten (the CUDA sorter uses them as its second buffers).
template <>
class RadixSorter<CpuExec> {
 public:
  void reserve(size_t capacity) { m_pairs.reserve(capacity); }
  void sort_pairs(uint32_t* keys_in, uint32_t* vals_in, uint32_t* keys_out, uint32_t* vals_out, int n,
                  int /*end_bit*/) {
    tally_launch("radix sort (CUB)");  // the name the GPU's sort has
    CpuExec::submit([this, keys_in, vals_in, keys_out, vals_out, n] {
      m_pairs.resize(n);
#pragma omp parallel for schedule(static)
      for (int i = 0; i < n; ++i) m_pairs[i] = {keys_in[i], vals_in[i]};
      // libstdc++ parallel mode (OpenMP); pairs compare by (key, original index) -> stable.
      __gnu_parallel::sort(m_pairs.begin(), m_pairs.end());
#pragma omp parallel for schedule(static)
      for (int i = 0; i < n; ++i) {
        keys_out[i] = m_pairs[i].first;
        vals_out[i] = m_pairs[i].second;
      }
    });
  }

 private:
  std::vector<std::pair<uint32_t, uint32_t>> m_pairs;
};

template <>
class Scanner<CpuExec> {
 public:
  void reserve(size_t) {}
  // out[i] = sum of in[0..i-1]; *total = sum of all (written to "device" memory).
  void exclusive_sum(const int* in, int* out, int n, int* total) {
    tally_launch(n == 0 ? "memset" : "exclusive scan (CUB)");  // as the GPU's scan
    if (n) tally_launch("scan total");
    CpuExec::submit([in, out, n, total] {
      int acc = 0;
      for (int i = 0; i < n; ++i) {
        int v = in[i];
        out[i] = acc;
        acc += v;
      }
      *total = acc;
    });
  }
  // out[i] = f(0) + ... + f(i - 1) for i < n (as the CUDA scanner: no total).
  template <class F>
  void exclusive_sum_of(const F& f, int* out, int n) {
    if (!n) return;
    tally_launch("exclusive scan (CUB)");
    CpuExec::submit([f, out, n] {
      int acc = 0;
      for (int i = 0; i < n; ++i) {
        const int v = f(i);
        out[i] = acc;
        acc += v;
      }
    });
  }
  // data[i] = sum of the old data[0..i-1], in place (n <= the reserved capacity + 1).
  void exclusive_sum_in_place(int* data, int n) {
    if (!n) return;
    tally_launch("exclusive scan (CUB)");
    CpuExec::submit([data, n] {
      int acc = 0;
      for (int i = 0; i < n; ++i) {
        const int v = data[i];
        data[i] = acc;
        acc += v;
      }
    });
  }
};

inline int bits_for(uint64_t max_value) {
  int b = 1;
  while (b < 32 && (uint64_t(1) << b) <= max_value) ++b;
  return b;
}

}  // namespace sph
