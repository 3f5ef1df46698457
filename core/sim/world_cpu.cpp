#include "core/sim/world_impl.h"

namespace sph {
std::unique_ptr<World> create_world_cpu(const SceneConfig& scene) {
  return std::make_unique<WorldImpl<CpuExec>>(scene);
}
}  // namespace sph
