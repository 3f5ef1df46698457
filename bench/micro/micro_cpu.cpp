#include "bench/micro/micro_ops.h"

namespace sph::micro {
std::vector<MicroCase> cases_cpu(const std::vector<int>& sizes) { return make_cases<CpuExec>(sizes); }
#ifndef SPINDRIFT_HAVE_CUDA
std::vector<MicroCase> cases_cuda(const std::vector<int>&) { return {}; }
bool cuda_available() { return false; }
#endif
}  // namespace sph::micro
