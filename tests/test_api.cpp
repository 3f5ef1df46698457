// The C++ wrapper (spindrift.hpp) and the readout against the engine itself: this test
// links only libspindrift, whose exported sph:: symbols it also calls, so that the
// particles read through the C API can be compared with World::snapshot() of a world
// built from the same scene and stepped the same number of times.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <string>

#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "spindrift.hpp"
#include "strategies/builtin.h"

namespace {
const char* kScene = R"(
[domain]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.3]
[resolution]
spacing = 0.02
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.16, 0.12, 0.12]
[physics]
sound_speed = 10.0
[adaptivity]
enabled = true
[strategies.split]
type = "surface_only"
)";
}  // namespace

TEST(ApiCpp, RaiiWorldAndExceptions) {
  spd_create_options o;
  spd_create_options_init(&o);
  o.backend = SPD_BACKEND_CPU;
  spindrift::World w = spindrift::World::from_string(kScene, "box", &o);
  spindrift::World moved = std::move(w);
  EXPECT_EQ(w.handle(), nullptr);
  moved.step();
  EXPECT_EQ(moved.steps(), 1);
  EXPECT_EQ(moved.get_param("strategies.split.type"), "\"surface_only\"");
  try {
    moved.set_param("resolution.h_ratio", "3.0");
    FAIL() << "expected spindrift::Error";
  } catch (const spindrift::Error& e) {
    EXPECT_EQ(e.status(), SPD_ERR_UNSUPPORTED);
    EXPECT_NE(std::string(e.what()).find("resolution.h_ratio"), std::string::npos) << e.what();
  }
  try {
    spindrift::World::from_string("[domain]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n[[fluid]]\nmin = [0, 0, 0]\n"
                                  "max = [0.5, 0.5, 0.5]\n[resolution]\nspacing = 0.1\n[physics]\nrho = 1000.0\n",
                                  "typo.toml", &o);
    FAIL() << "expected spindrift::Error";
  } catch (const spindrift::Error& e) {
    EXPECT_EQ(e.status(), SPD_ERR_CONFIG);
    EXPECT_NE(std::string(e.what()).find("physics.rho"), std::string::npos) << e.what();
  }
}

TEST(ApiCpp, ReadoutEqualsWorldSnapshot) {
  spd_create_options o;
  spd_create_options_init(&o);
  o.backend = SPD_BACKEND_CPU;
  spindrift::World w = spindrift::World::from_string(kScene, "box", &o);
  sph::register_builtin_strategies(sph::StrategyRegistry::global());
  sph::SceneConfig sc = sph::load_scene_from_string(kScene, "box");
  auto ref = sph::World::create(sc, sph::Backend::Cpu);
  for (int i = 0; i < 8; ++i) {
    w.step();
    ref->step();
  }
  spindrift::Particles p = w.particles();
  sph::FrameSnapshot f = ref->snapshot();
  ASSERT_EQ(p.size(), f.count());
  EXPECT_GT(std::count(p.level.begin(), p.level.end(), int8_t(1)), 0);  // it split: adaptivity is exercised
  // Same engine, same scene, same steps: the same particles, compared by id.
  auto order = [](const std::vector<int64_t>& id) {
    std::vector<size_t> o(id.size());
    std::iota(o.begin(), o.end(), 0);
    std::sort(o.begin(), o.end(), [&](size_t a, size_t b) { return id[a] < id[b]; });
    return o;
  };
  auto oa = order(p.id), ob = order(f.id);
  for (size_t k = 0; k < oa.size(); ++k) {
    size_t i = oa[k], j = ob[k];
    ASSERT_EQ(p.id[i], f.id[j]);
    ASSERT_EQ(p.level[i], f.level[j]);
    for (int a = 0; a < 3; ++a) {
      ASSERT_EQ(p.position[3 * i + a], f.position[3 * j + a]) << "particle id " << p.id[i];
      ASSERT_EQ(p.velocity[3 * i + a], f.velocity[3 * j + a]) << "particle id " << p.id[i];
    }
  }
}
