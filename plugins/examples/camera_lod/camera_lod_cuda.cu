// camera_lod on the CUDA backend: the same functor, launched as a CUDA kernel.
#include "core/exec/cuda_exec.cuh"
#include "plugins/examples/camera_lod/camera_lod.h"

namespace lod {
void register_cuda(sph::PluginRegistrar& r) {
  r.add_split(CameraLod<sph::CudaExec>::kId, sph::Backend::Cuda,
              [](const sph::Params& p) { return std::make_unique<CameraLod<sph::CudaExec>>(p); });
}
}  // namespace lod
