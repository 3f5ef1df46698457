#include <cuda_profiler_api.h>
#include <cuda_runtime.h>

#include <cstdlib>
#include <cstring>

#include "core/exec/backend.h"
#include "core/exec/cuda_exec.cuh"

namespace sph {

bool cuda_compiled() { return true; }
bool cuda_available() {
  int n = 0;
  if (cudaGetDeviceCount(&n) != cudaSuccess) {
    cudaGetLastError();
    return false;
  }
  return n > 0;
}
std::string cuda_device_name() {
  if (!cuda_available()) return {};
  cudaDeviceProp p{};
  if (cudaGetDeviceProperties(&p, 0) != cudaSuccess) return {};
  return p.name;
}
void cuda_profiler_range(bool on) {
  // Without a profiler attached both succeed and do nothing; a failure must not stay
  // behind as the last error, which the next launch check would report as its own.
  if ((on ? cudaProfilerStart() : cudaProfilerStop()) != cudaSuccess) cudaGetLastError();
}
namespace detail {
int sm_count() {
  static int n = [] {
    cudaDeviceProp p{};
    cudaGetDeviceProperties(&p, 0);
    return p.multiProcessorCount > 0 ? p.multiProcessorCount : 1;
  }();
  return n;
}
int64_t resident_threads() {
  static int64_t n = [] {
    cudaDeviceProp p{};
    cudaGetDeviceProperties(&p, 0);
    return int64_t(p.multiProcessorCount > 0 ? p.multiProcessorCount : 1) *
           int64_t(p.maxThreadsPerMultiProcessor > 0 ? p.maxThreadsPerMultiProcessor : 1024);
  }();
  return n;
}
int team_grid_per_sm() {
  // SPH_TEAM_GRID (a benchmark knob, bench/gpu_walk.sh MODE=grid): unset or "want" launches
  // one thread per lane and particle of capacity (the default since the 32nd session: 4M
  // particles 3.67 -> 3.11 ms/step on an H200, high_res 0.526 -> 0.519, bench/RESULTS.md);
  // an integer N > 0 caps a team launch at N blocks per SM (grid-stride beyond; 16 was the
  // default before), "resident" at the blocks an SM holds at once.
  static int n = [] {
    const char* e = std::getenv("SPH_TEAM_GRID");
    if (!e || !*e) return kTeamGridWant;
    if (std::strcmp(e, "want") == 0) return kTeamGridWant;
    if (std::strcmp(e, "resident") == 0) return kTeamGridResident;
    char* end = nullptr;
    long v = std::strtol(e, &end, 10);
    if (*end != 0 || v < 1 || v > 1024)
      throw DeviceError(std::string("SPH_TEAM_GRID must be a count of blocks per SM (1 to 1024), \"resident\" or "
                                    "\"want\", not \"") + e + "\"");
    return int(v);
  }();
  return n;
}
cudaStream_t& stream() {
  thread_local cudaStream_t s = nullptr;  // 0: the legacy default stream
  return s;
}
cudaStream_t capture_stream() {
  // One per thread, so that worlds stepped on different threads record independently.
  // Never destroyed: it lives as long as the thread's CUDA context use.
  thread_local cudaStream_t s = [] {
    cudaStream_t t = nullptr;
    cuda_check(cudaStreamCreateWithFlags(&t, cudaStreamNonBlocking), "creation of a CUDA graph capture stream");
    return t;
  }();
  return s;
}
bool& replaying() {
  thread_local bool on = false;
  return on;
}
void replay_violation(const char* what) {
  replaying() = false;
  stream() = nullptr;
  throw_graph_violation(what, "");
}
}  // namespace detail

}  // namespace sph
