#include "core/algo/sort_scan_cuda.cuh"
#include "core/exec/cuda_exec.cuh"
#include "bench/micro/micro_ops.h"

namespace sph::micro {
bool cuda_available() {
  int n = 0;
  return cudaGetDeviceCount(&n) == cudaSuccess && n > 0;
}
std::vector<MicroCase> cases_cuda(const std::vector<int>& sizes) { return make_cases<CudaExec>(sizes); }
}  // namespace sph::micro
