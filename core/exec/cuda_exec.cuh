// CUDA backend: the same functor bodies as CpuExec, launched through one generic
// __global__ template. Only included from .cu files.
#pragma once
#include <cuda_runtime.h>

#include <cstdint>
#include <string>
#include <utility>

#include "core/base/error.h"
#include "core/exec/backend.h"
#include "core/exec/launch_tally.h"
#include "core/neighbors/grid.h"

namespace sph {

// SPH_PDL (build-time; 1, the default since the 36th session, or 0): the engine's kernels launch with
// programmatic stream serialization (Hopper's programmatic dependent launch): a kernel may
// be scheduled while the one before it in the stream drains, and its threads wait at
// their start (griddepcontrol.wait) until that one has completed and its writes are
// visible, so every read and write of a kernel still follows the whole of the one before.
// What it can save is the gap between two kernels of a step (launch and ramp-up), about a
// dozen times a step. Captured into the step's CUDA graph as programmatic edges. H100,
// 36th session (bench/RESULTS.md): split_merge 0.2033 -> 0.2002 ms/step, low_res 0.1279
// -> 0.1257; high_res (0.5147) and the 4M column (3.211), whose steps are a few long
// kernels, unchanged; the parity suite passes with it.
#ifndef SPH_PDL
#define SPH_PDL 1
#endif
namespace detail {
__device__ __forceinline__ void pdl_wait() {
#if SPH_PDL && defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
  asm volatile("griddepcontrol.wait;" ::: "memory");
#endif
}
template <class F>
__global__ void generic_kernel(int n, F f) {
  pdl_wait();
  const int64_t i = int64_t(blockIdx.x) * blockDim.x + threadIdx.x;  // the last block may pass 2^31
  if (i < n) f(int(i));
}
// Grid-stride loop up to a count kept on the device: no host round trip to learn it.
template <class F>
__global__ void generic_kernel_dev(const int* __restrict__ count, F f) {
  pdl_wait();
  const int64_t n = *count;  // 64-bit steps: i + stride may pass 2^31 near the largest counts
  for (int64_t i = int64_t(blockIdx.x) * blockDim.x + threadIdx.x; i < n; i += int64_t(gridDim.x) * blockDim.x)
    f(int(i));
}
// A team of T lanes (T a power of two up to 32, aligned within a warp) per particle:
// each lane gathers over its share of every row's candidates (RowSplit), the partial sums are added
// with warp shuffles, and lane 0 writes the result. Grid-stride over a device count.
// SPH_TEAM_MIN_BLOCKS (build-time tuning, 0 = the compiler's choice) asks for that many
// resident blocks of 128 threads per SM, which caps the registers per thread. 8 (at most
// 64 registers) is the default: on an H100 the force kernel then runs 8 instead of 7
// blocks per SM despite a few spilled registers, and whole steps are 2-15% faster than
// without bounds (bench/RESULTS.md, bench/gpu_variants.sh).
#ifndef SPH_TEAM_MIN_BLOCKS
#define SPH_TEAM_MIN_BLOCKS 8
#endif
// SPH_DENSITY_MIN_BLOCKS: the same for the density pass at one lane per particle (a
// functor with kDensityTeam, DensityPassT), which has fewer live values than the force
// pass: with 10 blocks per SM for every team kernel its phase took 0.334 instead of 0.375
// ms/step in high_res on an H100, while the force pass took 0.430 instead of 0.411 and
// split_merge (4 lanes) lost 7 % (26th session), so its bound is its own, at one lane
// only (several lanes: SPH_DENSITY_LANES_MIN_BLOCKS below). 10 was the default from the
// 26th session (on the H100 high_res 0.6715 against 0.6996 ms/step with 8, the 4M scene
// 4.91 against 5.04; 12 no faster than 8, 16 slower: bench/gpu_walk.sh MODE=bounds).
// Since the neighbour row bits (30th session) the pass records the bits too, and 9 (the
// default since the 32nd session; ptxas: 56 registers and 68 B of spill loads against 48
// and 86 B) is faster on
// the H100: high_res 0.5146 / 0.5118 against 0.5298 / 0.5267 ms/step, 4M 3.208 against
// 3.246; 12 is 6.5 % slower on the H200 (bench/RESULTS.md, 32nd session).
#ifndef SPH_DENSITY_MIN_BLOCKS
#define SPH_DENSITY_MIN_BLOCKS 9
#endif
#if SPH_DENSITY_MIN_BLOCKS < 1
#error "SPH_DENSITY_MIN_BLOCKS must be at least 1 (SPH_TEAM_MIN_BLOCKS=0 turns every team bound off)"
#endif
// SPH_FORCES_MIN_BLOCKS: the same for the force pass at one lane (kForcesTeam:
// ForcesPassT and ForcesIntegratePassT). 9 (the default): on the H100 high_res 0.6634
// against 0.6712 ms/step with 8, the 4M scene 4.89 against 4.92; 6 and 7 lose (0.702,
// 0.704), and 10 for every team kernel gave this pass 0.430 against 0.411 (26th session).
#ifndef SPH_FORCES_MIN_BLOCKS
#define SPH_FORCES_MIN_BLOCKS 9
#endif
#if SPH_FORCES_MIN_BLOCKS < 1
#error "SPH_FORCES_MIN_BLOCKS must be at least 1 (SPH_TEAM_MIN_BLOCKS=0 turns every team bound off)"
#endif
// SPH_DENSITY_LANES_MIN_BLOCKS, SPH_FORCES_LANES_MIN_BLOCKS: the same two passes with
// several lanes per particle (the adaptive scenes' teams of 4, the heavy particles'
// launch), for sweeping them apart from the one-lane bounds (bench/gpu_walk.sh
// MODE=lanes); both default to SPH_TEAM_MIN_BLOCKS. On the H100 (27th session)
// density 10 and 12 and forces 9 and 10 make split_merge 2-5 % slower than 8.
#ifndef SPH_DENSITY_LANES_MIN_BLOCKS
#define SPH_DENSITY_LANES_MIN_BLOCKS SPH_TEAM_MIN_BLOCKS
#endif
#ifndef SPH_FORCES_LANES_MIN_BLOCKS
#define SPH_FORCES_LANES_MIN_BLOCKS SPH_TEAM_MIN_BLOCKS
#endif
#if SPH_TEAM_MIN_BLOCKS > 0 && (SPH_DENSITY_LANES_MIN_BLOCKS < 1 || SPH_FORCES_LANES_MIN_BLOCKS < 1)
#error "SPH_DENSITY_LANES_MIN_BLOCKS and SPH_FORCES_LANES_MIN_BLOCKS must be at least 1"
#endif
// A wrapper (SkipListed, OverList) names the pass it runs as Wrapped and takes its bounds.
template <int T, class F>
constexpr int team_min_blocks() {
  if constexpr (requires { typename F::Wrapped; })
    return team_min_blocks<T, typename F::Wrapped>();
  else if constexpr (requires { F::kDensityTeam; })
    return T == 1 ? SPH_DENSITY_MIN_BLOCKS : SPH_DENSITY_LANES_MIN_BLOCKS;
  else if constexpr (requires { F::kForcesTeam; })
    return T == 1 ? SPH_FORCES_MIN_BLOCKS : SPH_FORCES_LANES_MIN_BLOCKS;
  else
    return SPH_TEAM_MIN_BLOCKS;
}
#if SPH_TEAM_MIN_BLOCKS > 0
#define SPH_TEAM_BOUNDS(T, F) __launch_bounds__(128, team_min_blocks<T, F>())
#else
#define SPH_TEAM_BOUNDS(T, F)
#endif
// Thread group g (of T lanes, this thread lane `lane` of it, `mask` its lanes in the warp)
// runs its particle: last_first, the last particles go to the first thread groups
// (for_each_team_dev); order (performance.team_groups), group g takes particle order[g]. A
// particle's sums do not depend on where it runs, so every order gives the same bits.
template <int T, class F>
__device__ __forceinline__ void team_particle(F& f, int64_t g, int64_t n, int lane, unsigned mask,
                                              bool last_first, const int* __restrict__ order) {
  const int i = order ? order[g] : last_first ? int(n - 1 - g) : int(g);
  typename F::Acc a{};
  RowSplit rows{lane, T - 1};
  f.gather(i, rows, a);
#pragma unroll
  for (int off = T / 2; off > 0; off >>= 1)
#pragma unroll
    for (int k = 0; k < F::Acc::N; ++k) a.v[k] += __shfl_xor_sync(mask, a.v[k], off, T);
  if (lane == 0) f.finish(i, a);
}
template <int T, class F>
__global__ void SPH_TEAM_BOUNDS(T, F) team_kernel_dev(const int* __restrict__ count, F f, bool last_first,
                                                      const int* __restrict__ order) {
  pdl_wait();
  const int64_t n = *count;
  const int lane = int(threadIdx.x) & (T - 1);
  const unsigned mask = T == 32 ? 0xffffffffu : (((1u << T) - 1u) << ((threadIdx.x & 31u) & ~unsigned(T - 1)));
  const int64_t stride = int64_t(gridDim.x) * blockDim.x;
  for (int64_t t = int64_t(blockIdx.x) * blockDim.x + threadIdx.x; t / T < n; t += stride)
    team_particle<T>(f, t / T, n, lane, mask, last_first, order);
}
// SPH_TEAM_DISPATCH (build-time, 31st session experiment): 0 (the default) hands thread
// group t to thread t of a grid-stride launch, so a block keeps its SM slot until its
// slowest warp is done; 1 launches at most the blocks the SMs hold at once: warp w takes
// batch w (32 lanes' thread groups), then, where there are more batches than warps,
// draws batch W + d from a ticket d (one atomic per draw, W the launch's warps), so that
// a warp that finishes early takes more instead of idling in its block. The first batch
// needs no draw, and no warp counts itself out: in the first version (41fa4cb) every
// warp drew its first batch at the start and counted itself out behind a fence at the
// end, and low_res was 16 % slower on an H200 (which of the two cost is not measured).
// The thread-group index t, and so the particle
// (order, last_first), is the same either way, so the results are the same bit for bit.
#ifndef SPH_TEAM_DISPATCH
#define SPH_TEAM_DISPATCH 0
#endif
// The ticket of team_kernel_warps: where there are more batches than warps, every warp
// draws exactly once past the last batch, so the draw that returns the launch's last
// ticket puts it back to 0 for the next launch; where there are not, no warp draws.
// One per translation unit: the engine's launches go to one stream in order, so no two
// team launches of a TU overlap.
#if SPH_TEAM_DISPATCH
static __device__ unsigned team_ticket;
template <int T, class F>
__global__ void SPH_TEAM_BOUNDS(T, F) team_kernel_warps(const int* __restrict__ count, F f, bool last_first,
                                                        const int* __restrict__ order) {
  pdl_wait();
  const int64_t n = *count;
  const unsigned wl = threadIdx.x & 31u;
  const int lane = int(wl) & (T - 1);
  const unsigned mask = T == 32 ? 0xffffffffu : (((1u << T) - 1u) << (wl & ~unsigned(T - 1)));
  const int64_t batches = (n * T + 31) / 32;
  const int64_t warps = int64_t(gridDim.x) * (blockDim.x / 32u);
  // Where warps draw, a launch's draws are one per batch past the first W and one per
  // warp to stop: batches in all, the last returning batches - 1.
  const int64_t last = batches - 1;
  int64_t b = int64_t(blockIdx.x) * (blockDim.x / 32u) + (threadIdx.x >> 5);
  for (;;) {
    if (b < batches) {
      const int64_t t = b * 32 + wl;
      if (t / T < n) team_particle<T>(f, t / T, n, lane, mask, last_first, order);
    }
    if (batches <= warps) return;  // the first batches were all: no warp draws, the ticket stays 0
    unsigned d = 0;
    if (wl == 0) {
      d = atomicAdd(&team_ticket, 1u);
      if (int64_t(d) == last) atomicExch(&team_ticket, 0u);
    }
    d = __shfl_sync(0xffffffffu, d, 0);
    b = warps + d;
    if (b >= batches) break;
  }
}
#endif
// A tile of F::kTile consecutive particles per block (CpuExec::for_each_tile_dev): the
// phases of f.stage with a block barrier after each, then f.compute per particle; grid-
// stride over the tiles of a device count. The launch bounds allow 3 blocks of 256 per SM
// (at most 80 registers): shared memory, not registers, limits the blocks per SM.
template <class F>
__global__ void __launch_bounds__(F::kTile, 3) tile_kernel_dev(const int* __restrict__ count, F f) {
  extern __shared__ __align__(16) unsigned char smem[];
  pdl_wait();
  const int n = *count;
  for (int64_t p0 = int64_t(blockIdx.x) * F::kTile; p0 < n; p0 += int64_t(gridDim.x) * F::kTile) {
#pragma unroll 1
    for (int ph = 0; ph < F::kPhases; ++ph) {
      f.stage(ph, int(p0), int(threadIdx.x), n, smem);
      __syncthreads();
    }
    const int64_t i = p0 + threadIdx.x;
    if (i < n) f.compute(int(i), int(threadIdx.x), smem);
    __syncthreads();
  }
}
// The stream the engine's launches, copies and fills go to: the legacy default stream
// (0), so that they stay ordered with any other work of the process as they always were,
// except while World::step records a CUDA graph (performance.cuda_graphs): then they go to
// this thread's capture stream (created at its first capture, non-blocking, so that
// legacy-stream work of other threads neither joins nor breaks the capture). Recorded
// graphs are launched on the legacy stream again.
cudaStream_t& stream();

// Launches Kernel on the engine's stream. With SPH_PDL, while a
// step is being recorded into a CUDA graph (the capture stream; direct launches go to the
// legacy stream without it), with programmatic stream serialization, where the kernel's
// code came from PTX of compute capability 9.0 or later: only that code has the wait
// (pdl_wait); a build for an older architecture that runs on a newer card through the
// driver's JIT launches plainly. The check runs once per kernel, at its first launch
// (a direct one: the first step of every graph key runs directly, WorldImpl::step).
template <auto Kernel, class... A>
inline void launch(int grid, int block, size_t smem, A&&... args) {
#if SPH_PDL
  static const bool pdl = [] {
    cudaFuncAttributes fa{};
    if (cudaFuncGetAttributes(&fa, Kernel) != cudaSuccess) {
      cudaGetLastError();  // a failed query must not stay behind as the next launch's error
      return false;
    }
    return fa.ptxVersion >= 90;
  }();
  if (pdl && stream() != nullptr) {
    cudaLaunchConfig_t cfg{};
    cfg.gridDim = dim3(unsigned(grid));
    cfg.blockDim = dim3(unsigned(block));
    cfg.dynamicSmemBytes = smem;
    cfg.stream = stream();
    cudaLaunchAttribute at[1];
    at[0].id = cudaLaunchAttributeProgrammaticStreamSerialization;
    at[0].val.programmaticStreamSerializationAllowed = 1;
    cfg.attrs = at;
    cfg.numAttrs = 1;
    // A failure shows in the cudaGetLastError() that follows every launch of CudaExec.
    (void)cudaLaunchKernelEx(&cfg, Kernel, std::forward<A>(args)...);
    return;
  }
#endif
  Kernel<<<grid, block, smem, stream()>>>(std::forward<A>(args)...);
}
inline void cuda_check(cudaError_t e, const char* phase, const std::string& detail = {}) {
  if (e != cudaSuccess) {
    std::string msg = std::string("CUDA error in ") + phase + ": " + cudaGetErrorString(e);
    if (!detail.empty()) msg += " (" + detail + ")";
    throw DeviceError(msg);
  }
}
int sm_count();
int64_t resident_threads();  // SMs times the threads one SM holds at once
// Team launches' grid (backend_cuda.cu, SPH_TEAM_GRID): blocks per SM, or one of these two
// (kTeamGridWant, one thread per lane and particle of capacity, is the default).
constexpr int kTeamGridResident = 0, kTeamGridWant = -1;
int team_grid_per_sm();
// The blocks of kernel k that one SM holds at once (asked once per kernel by the caller).
template <class K>
int resident_blocks(K k, int block) {
  int nb = 0;
  if (cudaOccupancyMaxActiveBlocksPerMultiprocessor(&nb, k, block, 0) != cudaSuccess || nb < 1) {
    cudaGetLastError();
    nb = 1;
  }
  return nb;
}
cudaStream_t capture_stream();
bool& replaying();
[[noreturn]] void replay_violation(const char* what);
}  // namespace detail

struct CudaExec {
  static constexpr Backend backend = Backend::Cuda;
  static constexpr int block = 128;

  template <class F>
  static void for_each(const char* name, int64_t n, const F& f) {
    if (n > 0) tally_launch(name);
    if (n <= 0 || detail::replaying()) return;
    int grid = static_cast<int>((n + block - 1) / block);
    detail::launch<detail::generic_kernel<F>>(grid, block, 0, static_cast<int>(n), f);
    cudaError_t e = cudaGetLastError();  // the message is built only on failure
    if (e != cudaSuccess) detail::cuda_check(e, name, "launch of " + std::to_string(n) + " threads");
  }
  template <class F>
  static void for_each_dev(const char* name, const int* d_count, int64_t capacity, const F& f) {
    if (capacity > 0) tally_launch(name);
    if (capacity <= 0 || detail::replaying()) return;
    int64_t want = (capacity + block - 1) / block;
    int64_t cap = int64_t(detail::sm_count()) * 16;
    int grid = static_cast<int>(want < cap ? want : cap);
    detail::launch<detail::generic_kernel_dev<F>>(grid, block, 0, d_count, f);
    cudaError_t e = cudaGetLastError();
    if (e != cudaSuccess) detail::cuda_check(e, name, "launch over capacity " + std::to_string(capacity));
  }

  // last_first: thread group t takes particle n - 1 - t instead of t. Blocks start in
  // index order, so the particles at the end of the order start first
  // (performance.team_order). order, where not null: thread group t takes particle
  // order[t], a permutation of [0, *d_count) (performance.team_groups). The
  // results are the same bit for bit.
  template <class F>
  static void for_each_team_dev(const char* name, const int* d_count, int64_t capacity, int lanes, const F& f,
                                bool last_first = false, const int* order = nullptr) {
    switch (lanes) {
      case 1: return team_launch<1>(name, d_count, capacity, f, last_first, order);
      case 2: return team_launch<2>(name, d_count, capacity, f, last_first, order);
      case 4: return team_launch<4>(name, d_count, capacity, f, last_first, order);
      case 8: return team_launch<8>(name, d_count, capacity, f, last_first, order);
      case 16: return team_launch<16>(name, d_count, capacity, f, last_first, order);
      case 32: return team_launch<32>(name, d_count, capacity, f, last_first, order);
      default: throw DeviceError(std::string(name) + ": lanes per particle must be 1, 2, 4, 8, 16 or 32, not " +
                                 std::to_string(lanes));
    }
  }
  template <int T, class F>
  static void team_launch(const char* name, const int* d_count, int64_t capacity, const F& f, bool last_first,
                          const int* order) {
    if (capacity > 0) tally_launch(name);
    if (capacity <= 0 || detail::replaying()) return;
    int64_t want = (capacity * T + block - 1) / block;
#if SPH_TEAM_DISPATCH
    // As many blocks as the SMs hold at once (the kernel's occupancy, asked once).
    static const int per_sm = detail::resident_blocks(detail::team_kernel_warps<T, F>, block);
    int64_t cap = int64_t(detail::sm_count()) * per_sm;
    int grid = static_cast<int>(want < cap ? want : cap);
    detail::launch<detail::team_kernel_warps<T, F>>(grid, block, 0, d_count, f, last_first, order);
#else
    const int g = detail::team_grid_per_sm();
    int64_t cap = want;
    if (g == detail::kTeamGridResident) {
      static const int per_sm = detail::resident_blocks(detail::team_kernel_dev<T, F>, block);
      cap = int64_t(detail::sm_count()) * per_sm;
    } else if (g > 0) {
      cap = int64_t(detail::sm_count()) * g;
    }
    // At most 2^31 - 1 blocks (CUDA's limit and an int); the grid-stride loop covers the rest.
    if (cap > int64_t(0x7fffffff)) cap = int64_t(0x7fffffff);
    int grid = static_cast<int>(want < cap ? want : cap);
    detail::launch<detail::team_kernel_dev<T, F>>(grid, block, 0, d_count, f, last_first, order);
#endif
    cudaError_t e = cudaGetLastError();
    if (e != cudaSuccess)
      detail::cuda_check(e, name, "launch over capacity " + std::to_string(capacity) + " with " + std::to_string(T) +
                                      " lanes per particle");
  }

  template <class F>
  static void for_each_tile_dev(const char* name, const int* d_count, int64_t capacity, size_t smem_bytes,
                                const F& f) {
    if (capacity > 0) tally_launch(name);
    if (capacity <= 0 || detail::replaying()) return;
    // Shared memory beyond 48 KB per block must be asked for, once per kernel and size.
    static size_t allowed = 48 * 1024;
    if (smem_bytes > allowed) {
      cudaError_t e = cudaFuncSetAttribute(detail::tile_kernel_dev<F>, cudaFuncAttributeMaxDynamicSharedMemorySize,
                                           int(smem_bytes));
      if (e != cudaSuccess)
        detail::cuda_check(e, name, std::to_string(smem_bytes) + " bytes of shared memory per block are more than this "
                                    "GPU gives; lower performance.staged_capacity or set performance.staged_search = false");
      allowed = smem_bytes;
    }
    int64_t want = (capacity + F::kTile - 1) / F::kTile;
    int64_t cap = int64_t(detail::sm_count()) * 8;
    int grid = static_cast<int>(want < cap ? want : cap);
    detail::launch<detail::tile_kernel_dev<F>>(grid, F::kTile, smem_bytes, d_count, f);
    cudaError_t e = cudaGetLastError();
    if (e != cudaSuccess)
      detail::cuda_check(e, name, "launch over capacity " + std::to_string(capacity) + " with " +
                                      std::to_string(smem_bytes) + " bytes of shared memory per tile");
  }

  // Threads the GPU holds at once (lanes_per_particle = "auto" fills them).
  static int64_t resident_threads() { return detail::resident_threads(); }

  static void* alloc(size_t bytes, const char* what) {
    void* p = nullptr;
    if (bytes == 0) bytes = 64;
    cudaError_t e = cudaMalloc(&p, bytes);
    if (e != cudaSuccess) {
      size_t free_b = 0, total_b = 0;
      cudaGetLastError();
      cudaMemGetInfo(&free_b, &total_b);
      throw DeviceError(std::string("out of GPU memory allocating ") + what + ": " + std::to_string(bytes) +
                        " bytes requested, " + std::to_string(free_b) + " of " + std::to_string(total_b) +
                        " bytes free; reduce the particle count (resolution.target_count or the fluid boxes), or for a two-scale "
                        "scene adaptivity.capacity_factor");
    }
    return p;
  }
  static void free(void* p) { if (p) cudaFree(p); }
  // Page-locked host memory for asynchronous device-to-host copies, and events that
  // tell when such a copy has landed (no device-wide synchronisation).
  static void* alloc_pinned(size_t bytes, const char* what) {
    void* p = nullptr;
    cudaError_t e = cudaMallocHost(&p, bytes ? bytes : 64);
    if (e != cudaSuccess) detail::cuda_check(e, "page-locked host allocation", std::string(what) + ", " + std::to_string(bytes) + " bytes");
    return p;
  }
  static void free_pinned(void* p) { if (p) cudaFreeHost(p); }
  // Host copies, event records and synchronisations run on the legacy stream and never
  // inside a step that is being recorded into or replayed from a CUDA graph.
  static void direct_only(const char* what) {
    if (detail::replaying() || detail::stream()) detail::replay_violation(what);
  }
  static void to_host_async(void* h, const void* d, size_t bytes) {
    direct_only("an asynchronous copy to the host");
    if (bytes) tally_launch("asynchronous copy to the host");
    if (bytes) detail::cuda_check(cudaMemcpyAsync(h, d, bytes, cudaMemcpyDeviceToHost), "asynchronous copy to host");
  }
  static void* event_create() {
    cudaEvent_t ev = nullptr;
    detail::cuda_check(cudaEventCreateWithFlags(&ev, cudaEventDisableTiming), "event creation");
    return ev;
  }
  static void event_record(void* ev) {
    direct_only("an event record");
    detail::cuda_check(cudaEventRecord(static_cast<cudaEvent_t>(ev)), "event record");
  }
  static void event_wait(void* ev) {
    direct_only("an event wait");
    detail::cuda_check(cudaEventSynchronize(static_cast<cudaEvent_t>(ev)), "event wait (an earlier kernel failed)");
  }
  static void event_destroy(void* ev) { if (ev) cudaEventDestroy(static_cast<cudaEvent_t>(ev)); }
  static void copy(void* dst, const void* src, size_t bytes) {
    if (bytes) tally_launch("device copy");
    if (bytes && !detail::replaying())
      detail::cuda_check(cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToDevice, detail::stream()), "device copy");
  }
  // Synchronous copies (never inside a recorded or replayed step).
  static void to_host(void* h, const void* d, size_t bytes) {
    direct_only("a copy to the host");
    if (bytes) tally_launch("copy to the host (synchronous)");
    if (bytes) detail::cuda_check(cudaMemcpy(h, d, bytes, cudaMemcpyDeviceToHost), "copy to host");
  }
  static void from_host(void* d, const void* h, size_t bytes) {
    direct_only("a copy to the device");
    if (bytes) tally_launch("copy to the device (synchronous)");
    if (bytes) detail::cuda_check(cudaMemcpy(d, h, bytes, cudaMemcpyHostToDevice), "copy to device");
  }
  static void fill_bytes(void* d, int value, size_t bytes) {
    if (bytes) tally_launch("memset");
    if (bytes && !detail::replaying())
      detail::cuda_check(cudaMemsetAsync(d, value, bytes, detail::stream()), "memset");
  }
  static void sync() {
    direct_only("a device synchronisation");
    tally_launch("device synchronisation");
    detail::cuda_check(cudaDeviceSynchronize(), "device synchronize");
  }

  // --- CUDA graphs (World::step; docs/ARCHITECTURE.md, "CUDA graphs per step") ---
  static constexpr bool supports_graphs = true;
  // Records every launch, copy and fill on this thread's capture stream until graph_end(),
  // which returns the instantiated graph (an opaque handle for graph_launch / graph_destroy).
  static void graph_begin() {
    cudaStream_t s = detail::capture_stream();
    detail::cuda_check(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal), "begin of a CUDA graph capture");
    detail::stream() = s;
  }
  static void* graph_end() {
    cudaGraph_t g = nullptr;
    detail::stream() = nullptr;
    cudaError_t e = cudaStreamEndCapture(detail::capture_stream(), &g);
    if (e != cudaSuccess) {
      if (g) cudaGraphDestroy(g);
      cudaGetLastError();
      detail::cuda_check(e, "CUDA graph capture of a step",
                         "something in the step cannot be captured; set performance.cuda_graphs = false");
    }
    cudaGraphExec_t x = nullptr;
    e = cudaGraphInstantiate(&x, g, 0);
    cudaGraphDestroy(g);
    detail::cuda_check(e, "instantiation of a step's CUDA graph", "set performance.cuda_graphs = false to run without");
    return x;
  }
  // Abandons a capture that an exception interrupted (the stream leaves capture mode).
  static void graph_abort() {
    detail::stream() = nullptr;
    cudaStreamCaptureStatus st = cudaStreamCaptureStatusNone;
    if (cudaStreamIsCapturing(detail::capture_stream(), &st) == cudaSuccess && st != cudaStreamCaptureStatusNone) {
      cudaGraph_t g = nullptr;
      cudaStreamEndCapture(detail::capture_stream(), &g);
      if (g) cudaGraphDestroy(g);
    }
    cudaGetLastError();
  }
  // On the legacy stream, like every direct launch: ordered with all the process's work.
  static void graph_launch(void* x) {
    detail::cuda_check(cudaGraphLaunch(static_cast<cudaGraphExec_t>(x), cudaStreamLegacy), "launch of a step's CUDA graph");
  }
  static void graph_destroy(void* x) { if (x) cudaGraphExecDestroy(static_cast<cudaGraphExec_t>(x)); }
  static void set_replaying(bool on) { detail::replaying() = on; }
  static void check(const char* phase) { detail::cuda_check(cudaGetLastError(), phase); }
};

}  // namespace sph
