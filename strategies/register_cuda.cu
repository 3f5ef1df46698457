// Built-in strategies on the CUDA backend: the same functors, launched as CUDA kernels.
#include "core/exec/cuda_exec.cuh"
#include "strategies/builtin.h"
#include "strategies/register_all.h"

namespace sph {

void register_builtin_cuda(StrategyRegistry& r) { detail::register_builtin_for<CudaExec>(r); }

}  // namespace sph
