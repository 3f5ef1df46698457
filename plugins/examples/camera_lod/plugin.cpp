// The plugin's entry point: registers camera_lod for every backend this build has.
// SPINDRIFT_PLUGIN_HAVE_CUDA is defined by spindrift_add_plugin() when the plugin has
// CUDA sources and nvcc is available.
#include "plugins/examples/camera_lod/camera_lod.h"

namespace {
void register_camera_lod(sph::PluginRegistrar& r) {
  lod::register_cpu(r);
#if defined(SPINDRIFT_PLUGIN_HAVE_CUDA)
  lod::register_cuda(r);
#endif
}
}  // namespace

SPINDRIFT_PLUGIN("camera_lod", "1.0.0", register_camera_lod)
