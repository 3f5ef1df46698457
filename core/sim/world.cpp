#include "core/sim/world.h"

#include "core/base/error.h"

namespace sph {

#if !defined(SPINDRIFT_HAVE_CUDA)
std::unique_ptr<World> create_world_cuda(const SceneConfig&) {
  throw ConfigError("this build has no CUDA backend");
}
#endif

std::unique_ptr<World> World::create(const SceneConfig& scene, Backend backend) {
  return backend == Backend::Cuda ? create_world_cuda(scene) : create_world_cpu(scene);
}

}  // namespace sph
