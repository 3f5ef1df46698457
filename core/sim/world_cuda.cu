#include "core/algo/sort_scan_cuda.cuh"
#include "core/exec/cuda_exec.cuh"
#include "core/sim/world_impl.h"

namespace sph {
std::unique_ptr<World> create_world_cuda(const SceneConfig& scene) {
  return std::make_unique<WorldImpl<CudaExec>>(scene);
}
}  // namespace sph
