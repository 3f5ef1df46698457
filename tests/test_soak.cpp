// Soak (issue 9): 10 s of simulated split and merge. Ids stay unique, the blended mass
// sum_i Lambda_i m_i stays constant to rounding, device memory does not grow and the
// particle count stays within the capacity. CPU: a reduced dam break (label cpu); GPU:
// the paper's split_merge scene at full size (label gpu, test_soak_gpu).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"

namespace sph {
namespace {

std::string scene_path(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

struct Check {
  size_t count = 0;
  double blended_mass = 0;
  bool ids_unique = true;
};

Check check(World& w) {
  FrameSnapshot f = w.snapshot();
  Check c;
  c.count = f.count();
  std::set<int64_t> ids;
  for (size_t i = 0; i < f.count(); ++i) {
    c.blended_mass += double(f.blend[i]) * double(f.mass[i]);
    if (!ids.insert(f.id[i]).second) c.ids_unique = false;
  }
  return c;
}

void soak(const std::string& scene, const std::vector<std::string>& sets, Backend b, int every) {
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig s = load_scene(scene_path(scene), sets);
  auto w = World::create(s, b);
  const Check c0 = check(*w);
  const size_t bytes0 = w->device_bytes();
  const int64_t steps = int64_t(std::ceil(10.0 / s.dt - 1e-9));
  size_t peak = c0.count;
  double worst = 0;
  for (int64_t k = 1; k <= steps; ++k) {
    w->step();
    if (k % every != 0 && k != steps) continue;
    Check c = check(*w);
    ASSERT_TRUE(c.ids_unique) << "duplicate particle id at step " << k;
    const double rel = std::abs(c.blended_mass - c0.blended_mass) / c0.blended_mass;
    worst = std::max(worst, rel);
    ASSERT_LT(rel, 1e-5) << "sum of Lambda m drifted at step " << k << ": " << c.blended_mass << " vs "
                         << c0.blended_mass;
    ASSERT_LE(c.count, w->capacity()) << "step " << k;
    ASSERT_EQ(w->device_bytes(), bytes0) << "device memory grew by step " << k;
    peak = std::max(peak, c.count);
  }
  WorldStats st = w->stats();
  std::printf("soak %s: %lld steps (10 s), %lld splits, %lld merges, particles %zu -> %lld (peak %zu, capacity %zu), "
              "worst relative drift of sum Lambda m %.2e, device bytes %zu\n",
              scene.c_str(), (long long)steps, (long long)st.splits, (long long)st.merges, c0.count,
              (long long)st.count, peak, w->capacity(), worst, bytes0);
  EXPECT_GT(st.splits, 0) << "the soak must exercise splitting";
  EXPECT_GT(st.merges, 0) << "the soak must exercise merging";
}

#ifndef SOAK_GPU
TEST(Soak, TenSecondsOfSplitAndMergeOnTheCpu) {
  // 50 particles (spacing 0.04 m), nearly all split: about 12,400 steps, 30-60 s here.
  soak("scenes/tests/dam_break_small.toml",
       {"resolution.spacing=0.04", "adaptivity.enabled=true", "adaptivity.capacity_factor=10",
        "strategies.split={type=\"surface_only\"}", "checkpoint.every_frames=0"},
       Backend::Cpu, 250);
}
#else
TEST(SoakGpu, TenSecondsOfThePapersSplitMergeSceneOnTheGpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  soak("scenes/paper/split_merge.toml", {}, Backend::Cuda, 1000);
}
#endif

}  // namespace
}  // namespace sph
