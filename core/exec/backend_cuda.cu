#include <cuda_runtime.h>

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
cudaStream_t stream() {
  static cudaStream_t s = [] {
    cudaStream_t t = nullptr;
    cuda_check(cudaStreamCreate(&t), "creation of the engine's CUDA stream");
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
  throw DeviceError(std::string("internal error: ") + what +
                    " inside a step replayed from a CUDA graph; a strategy's per-step hook reads or writes the host. "
                    "Set performance.cuda_graphs = false, or make the strategy's graph_safe() return false");
}
}  // namespace detail

}  // namespace sph
