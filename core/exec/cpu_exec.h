// CPU backend: kernels are chunked OpenMP loops with the functor body inlined;
// "device" memory is aligned host memory. Sort through the standard library.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "core/base/error.h"
#include "core/exec/backend.h"
#include "core/exec/launch_tally.h"
#include "core/neighbors/grid.h"

namespace sph {

namespace detail {
// The CPU backend's emulation of CUDA graphs (performance.cuda_graphs; World::step runs
// the same host logic on both backends, so that it is tested here too). While a step is
// recorded, every launch, copy, fill, sort and scan is stored as a closure that holds its
// functor by value, as a CUDA graph holds a kernel's arguments, instead of running; the
// recorded closures run in order when the "graph" is launched. While a step is replayed,
// its host code runs with launches suppressed, as on the GPU. Thread-local, like the
// CUDA backend's capture stream, and defined in the engine (backend.cpp), not inline, so
// that a plugin (built with hidden inline functions) shares the engine's state.
using CpuGraph = std::vector<std::function<void()>>;
CpuGraph*& cpu_recording();  // the graph being recorded, or null
bool& cpu_replaying();
// A host copy, event or synchronisation inside a recorded or replayed step: the same
// internal error as on the CUDA backend (the recording is dropped, replaying ends).
[[noreturn]] void cpu_replay_violation(const char* what);
}  // namespace detail

struct CpuExec {
  static constexpr Backend backend = Backend::Cpu;

  // Runs work now, records it (a step being recorded into an emulated graph) or drops it
  // (a replayed step's host pass); name has been tallied by the caller.
  template <class G>
  static void submit(G&& work) {
    if (detail::CpuGraph* g = detail::cpu_recording()) {
      g->emplace_back(std::forward<G>(work));
      return;
    }
    if (detail::cpu_replaying()) return;
    work();
  }

  template <class F>
  static void for_each(const char* name, int64_t n, const F& f) {
    if (n <= 0) return;
    tally_launch(name);
    submit([n, f] { loop(n, f); });
  }
  // Launch over a count that lives in "device" memory (here: host memory), read when the
  // launch runs.
  template <class F>
  static void for_each_dev(const char* name, const int* d_count, int64_t capacity, const F& f) {
    if (capacity <= 0) return;
    tally_launch(name);  // a launch on the GPU even where the count is 0
    submit([d_count, f] { loop(*d_count, f); });
  }

  // A pass whose neighbour loop a team of lanes can share (see CudaExec). One lane does
  // the whole particle, f.gather(i, rows, acc) then f.finish(i, acc). With T > 1 lanes
  // the team is emulated: T gathers over the lanes' shares of the candidates, added in
  // the butterfly order of the GPU's xor shuffles, so that the CPU backend computes the
  // same sums in the same order as the GPU for every lanes_per_particle.
  // last_first: the GPU's thread group t takes particle n - 1 - t (performance.team_order),
  // or order[t] where order is not null (performance.team_groups); here the loop
  // runs in that order, with the same results.
  template <class F>
  static void for_each_team_dev(const char* name, const int* d_count, int64_t capacity, int lanes,
                                const F& f, bool last_first = false, const int* order = nullptr) {
    if (capacity <= 0) return;
    tally_launch(name);
    if (lanes < 1) lanes = 1;
    if (lanes > 32 || (lanes & (lanes - 1)))
      throw DeviceError("lanes per particle must be 1, 2, 4, 8, 16 or 32, not " + std::to_string(lanes));
    submit([d_count, lanes, f, last_first, order] { team_loop(*d_count, lanes, f, last_first, order); });
  }

  // A pass over tiles of F::kTile consecutive particles that share a block's memory
  // (core/neighbors/staged.h): for each tile, f.stage(phase, first, t, n, smem) for every
  // thread t of the tile and phase 0..F::kPhases-1 (a phase ends where the GPU's block
  // barrier is), then f.compute(i, t, smem) for each of its particles. Here a tile's
  // threads run one after the other, with a buffer of smem_bytes in place of shared memory.
  template <class F>
  static void for_each_tile_dev(const char* name, const int* d_count, int64_t capacity, size_t smem_bytes,
                                const F& f) {
    if (capacity <= 0) return;
    tally_launch(name);
    submit([d_count, smem_bytes, f] { tile_loop(*d_count, smem_bytes, f); });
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
  // Host copies, events and synchronisations never happen inside a recorded or replayed
  // step (as on the CUDA backend).
  static void direct_only(const char* what) {
    if (detail::cpu_recording() || detail::cpu_replaying()) detail::cpu_replay_violation(what);
  }
  static void to_host_async(void* h, const void* d, size_t bytes) {
    direct_only("an asynchronous copy to the host");
    if (bytes) {
      tally_launch("asynchronous copy to the host");
      std::memcpy(h, d, bytes);
    }
  }
  static void* event_create() { return nullptr; }
  static void event_record(void*) { direct_only("an event record"); }
  static void event_wait(void*) { direct_only("an event wait"); }
  static void event_destroy(void*) {}
  static void copy(void* dst, const void* src, size_t bytes) {
    if (!bytes) return;
    tally_launch("device copy");
    submit([dst, src, bytes] { std::memcpy(dst, src, bytes); });
  }
  static void to_host(void* h, const void* d, size_t bytes) {
    direct_only("a copy to the host");
    if (bytes) {
      tally_launch("copy to the host (synchronous)");
      std::memcpy(h, d, bytes);
    }
  }
  static void from_host(void* d, const void* h, size_t bytes) {
    direct_only("a copy to the device");
    if (bytes) {
      tally_launch("copy to the device (synchronous)");
      std::memcpy(d, h, bytes);
    }
  }
  static void fill_bytes(void* d, int value, size_t bytes) {
    if (!bytes) return;
    tally_launch("memset");
    submit([d, value, bytes] { std::memset(d, value, bytes); });
  }
  static void sync() {
    direct_only("a device synchronisation");
    tally_launch("device synchronisation");
  }
  static void check(const char* /*phase*/) {}

  // --- CUDA graphs, emulated (detail::cpu_recording; docs/ARCHITECTURE.md) ---
  static constexpr bool supports_graphs = true;
  static void graph_begin() { detail::cpu_recording() = new detail::CpuGraph; }
  static void* graph_end() {
    detail::CpuGraph* g = detail::cpu_recording();
    detail::cpu_recording() = nullptr;
    return g;
  }
  static void graph_abort() {
    delete detail::cpu_recording();
    detail::cpu_recording() = nullptr;
  }
  static void graph_launch(void* x) {
    for (const auto& work : *static_cast<detail::CpuGraph*>(x)) work();
  }
  static void graph_destroy(void* x) { delete static_cast<detail::CpuGraph*>(x); }
  static void set_replaying(bool on) { detail::cpu_replaying() = on; }

 private:
  template <class F>
  static void loop(int64_t n, const F& f) {
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) f(static_cast<int>(i));
  }
  template <class F>
  static void tile_loop(int64_t n, size_t smem_bytes, const F& f) {
    constexpr int T = F::kTile;
    const int64_t tiles = (n + T - 1) / T;
#pragma omp parallel
    {
      // One buffer per thread, kept across launches (grown when a launch needs more).
      struct alignas(16) Chunk {  // the 16-byte alignment of the Vec4 arrays in shared memory
        unsigned char b[16];
      };
      thread_local std::vector<Chunk> buf;
      if (buf.size() < smem_bytes / sizeof(Chunk) + 1) buf.resize(smem_bytes / sizeof(Chunk) + 1);
      unsigned char* sm = buf.data()->b;
#pragma omp for schedule(static)
      for (int64_t b = 0; b < tiles; ++b) {
        const int p0 = int(b * T);
        for (int ph = 0; ph < F::kPhases; ++ph)
          for (int t = 0; t < T; ++t) f.stage(ph, p0, t, int(n), sm);
        for (int t = 0; t < T && p0 + t < n; ++t) f.compute(p0 + t, t, sm);
      }
    }
  }
  template <class F>
  static void team_loop(int64_t n, int lanes, const F& f, bool last_first, const int* order) {
#pragma omp parallel for schedule(static)
    for (int64_t t = 0; t < n; ++t) {
      const int64_t i = order ? order[t] : last_first ? n - 1 - t : t;  // the GPU's order of thread groups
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
};

}  // namespace sph
