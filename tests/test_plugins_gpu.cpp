// GPU (label gpu): the camera_lod plugin's CUDA path and the C API on the CUDA backend.
// Run on a machine with an NVIDIA GPU: ctest -L gpu -R 'PluginsGpu|ApiGpu'.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/sim/world.h"
#include "plugins/host/plugin_loader.h"
#include "strategies/builtin.h"
#include "tests/camera_lod_pool.h"

using namespace sph;

namespace {
const std::string kPool =
    spindrift_test::pool_scene("type = \"camera_lod\"\nsplit_distance = 0.45\nmerge_distance = 0.6");

struct Counts {
  int64_t near_hi = 0, far_hi = 0, near_lo_default = 0, splits = 0;
};
Counts run(Backend b) {
  SceneConfig sc = load_scene_from_string(kPool, "pool.toml");
  auto w = World::create(sc, b);
  const Vec3d eye = w->camera().eye;
  w->step();
  w->step();
  FrameSnapshot f = w->snapshot();
  Counts c;
  const double tol = 0.5 * sc.spacing;
  for (size_t i = 0; i < f.count(); ++i) {
    double s = 0;
    for (int a = 0; a < 3; ++a) s += (f.position[3 * i + a] - eye[a]) * (f.position[3 * i + a] - eye[a]);
    double d = std::sqrt(s);
    if (f.level[i] == 1 && d < 0.45 + tol) ++c.near_hi;
    if (f.level[i] == 1 && d >= 0.45 + tol) ++c.far_hi;
    if (f.level[i] == 0 && f.state[i] == 0 && d < 0.45 - tol) ++c.near_lo_default;
  }
  c.splits = w->stats().splits;
  return c;
}
}  // namespace

TEST(PluginsGpu, CameraLodCudaPathSplitsLikeTheCpuPath) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  LoadedPlugin p = load_plugin(CAMERA_LOD_PLUGIN);
  ASSERT_TRUE(StrategyRegistry::global().has(StrategyKind::Split, "camera_lod", Backend::Cuda))
      << "the plugin was built without its CUDA path";
  Counts g = run(Backend::Cuda), c = run(Backend::Cpu);
  EXPECT_EQ(g.far_hi, 0);
  EXPECT_EQ(g.near_lo_default, 0);
  EXPECT_GT(g.near_hi, 400);
  // Same decisions up to particles sitting on the split sphere (float rounding).
  EXPECT_NEAR(double(g.splits), double(c.splits), 0.02 * double(c.splits) + 2);
}
