// camera_lod on the CPU backend (OpenMP loop over the same functor).
#include "core/exec/cpu_exec.h"
#include "plugins/examples/camera_lod/camera_lod.h"

namespace lod {
void register_cpu(sph::PluginRegistrar& r) {
  r.add_split(CameraLod<sph::CpuExec>::kId, sph::Backend::Cpu,
              [](const sph::Params& p) { return std::make_unique<CameraLod<sph::CpuExec>>(p); });
}
}  // namespace lod
