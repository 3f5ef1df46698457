// CPU backend: kernels are chunked OpenMP loops with the functor body inlined;
// "device" memory is aligned host memory. Sort through the standard library.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>

#include "core/base/error.h"
#include "core/exec/backend.h"
#include "core/exec/launch_tally.h"
#include "core/neighbors/grid.h"

namespace sph {

struct CpuExec {
  static constexpr Backend backend = Backend::Cpu;
  // No CUDA graphs on the CPU (World::step launches every step directly).
  static constexpr bool supports_graphs = false;

  template <class F>
  static void for_each(const char* name, int64_t n, const F& f) {
    if (n > 0) tally_launch(name);
    loop(n, f);
  }
  // Launch over a count that lives in "device" memory (here: host memory).
  template <class F>
  static void for_each_dev(const char* name, const int* d_count, int64_t capacity, const F& f) {
    if (capacity <= 0) return;
    tally_launch(name);  // a launch on the GPU even where the count is 0
    loop(*d_count, f);
  }

  // A pass whose neighbour loop a team of lanes can share (see CudaExec). One lane does
  // the whole particle, f.gather(i, rows, acc) then f.finish(i, acc). With T > 1 lanes
  // the team is emulated: T gathers over the lanes' shares of the candidates, added in
  // the butterfly order of the GPU's xor shuffles, so that the CPU backend computes the
  // same sums in the same order as the GPU for every lanes_per_particle.
  template <class F>
  static void for_each_team_dev(const char* name, const int* d_count, int64_t capacity, int lanes,
                                const F& f) {
    if (capacity <= 0) return;
    tally_launch(name);
    const int64_t n = *d_count;
    if (lanes < 1) lanes = 1;
    if (lanes > 32 || (lanes & (lanes - 1)))
      throw DeviceError("lanes per particle must be 1, 2, 4, 8, 16 or 32, not " + std::to_string(lanes));
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      typename F::Acc a[32], b[32];
      for (int l = 0; l < lanes; ++l) {
        a[l] = typename F::Acc{};
        RowSplit rows{l, lanes - 1};
        f.gather(int(i), rows, a[l]);
      }
      for (int off = lanes / 2; off > 0; off >>= 1) {  // a[l] += shfl_xor(a[l], off)
        for (int l = 0; l < lanes; ++l)
          for (int k = 0; k < F::Acc::N; ++k) b[l].v[k] = a[l].v[k] + a[l ^ off].v[k];
        for (int l = 0; l < lanes; ++l) a[l] = b[l];
      }
      f.finish(int(i), a[0]);
    }
  }

  // No GPU: lanes_per_particle = "auto" means one lane.
  static int64_t resident_threads() { return 0; }

  static void* alloc(size_t bytes, const char* what) {
    if (bytes == 0) bytes = 64;
    void* p = std::aligned_alloc(64, (bytes + 63) / 64 * 64);
    if (!p)
      throw DeviceError(std::string("out of host memory allocating ") + what + " (" +
                        std::to_string(bytes) + " bytes)");
    return p;
  }
  static void free(void* p) { std::free(p); }
  // Host memory for asynchronous device-to-host copies, and events that order them
  // (on the CPU every copy is complete when it returns).
  static void* alloc_pinned(size_t bytes, const char* what) { return alloc(bytes, what); }
  static void free_pinned(void* p) { std::free(p); }
  static void to_host_async(void* h, const void* d, size_t bytes) {
    if (bytes) {
      tally_launch("asynchronous copy to the host");
      std::memcpy(h, d, bytes);
    }
  }
  static void* event_create() { return nullptr; }
  static void event_record(void*) {}
  static void event_wait(void*) {}
  static void event_destroy(void*) {}
  static void copy(void* dst, const void* src, size_t bytes) {
    if (bytes) {
      tally_launch("device copy");
      std::memcpy(dst, src, bytes);
    }
  }
  static void to_host(void* h, const void* d, size_t bytes) {
    if (bytes) {
      tally_launch("copy to the host (synchronous)");
      std::memcpy(h, d, bytes);
    }
  }
  static void from_host(void* d, const void* h, size_t bytes) {
    if (bytes) {
      tally_launch("copy to the device (synchronous)");
      std::memcpy(d, h, bytes);
    }
  }
  static void fill_bytes(void* d, int value, size_t bytes) {
    if (bytes) {
      tally_launch("memset");
      std::memset(d, value, bytes);
    }
  }
  static void sync() { tally_launch("device synchronisation"); }
  static void check(const char* /*phase*/) {}

 private:
  template <class F>
  static void loop(int64_t n, const F& f) {
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) f(static_cast<int>(i));
  }
};

}  // namespace sph
