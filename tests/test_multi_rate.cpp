// Multi-rate time stepping (adaptivity.multi_rate, issue 8): level-0 particles in state
// default advance by 2 dt every second step, the others by dt every step; the second
// step of a pair keeps the first one's sort and widens the searches by a skin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/physics/sph_passes.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
#include "tests/multi_rate_exact.h"

using namespace sph;

namespace {

std::string scene_path(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

void register_once() {
  static bool done = false;
  if (done) return;
  done = true;
  register_builtin_strategies(StrategyRegistry::global());
}

SceneConfig small_split_merge(bool multi_rate, std::vector<std::string> extra = {}) {
  return sph::small_split_merge(SPINDRIFT_SOURCE_DIR, multi_rate, std::move(extra));
}

bool slow(const FrameSnapshot& f, size_t i) { return rate_slow(f.level[i], f.state[i]); }

double total_mass(const FrameSnapshot& f) {
  double m = 0;
  for (size_t i = 0; i < f.count(); ++i) m += double(f.blend[i]) * f.mass[i];
  return m;
}

}  // namespace

// The second step of a pair keeps the first step's cells and widens every search by the
// skin: each fast particle must still find exactly the neighbours a brute-force search
// over the positions it was summed at finds (|x_i - x_j| < max(h_i, h_j)), in the splashing
// dam break with both scales present. Slow particles are not summed: their counts stay.
TEST(MultiRate, SecondStepWithTheFirstSortFindsEveryNeighbour) {
  register_once();
  // Blends of 34 steps, so that particles finish blending on steps of both parities and
  // between decisions (the scene's 50 steps end on decision steps).
  SceneConfig s = small_split_merge(true, {"adaptivity.delta_lambda=0.03"});
  auto w = World::create(s, Backend::Cpu);
  // 1.0 to 1.6 s: the splash off the pillar, the fastest particles. Measured (the scene's
  // blends): with the skin set to 0 one particle of 260k checked misses a neighbour.
  EXPECT_GT(expect_second_steps_exact(*w, 1000, 1600), 200);
}

// The same with teams and a neighbour list, as on the CUDA backend: the first steps' passes
// with 4 lanes, the second steps' passes over the fast particles with 8 (their own list
// layout, written and read with the same lanes), and the second step after each decision
// (which sorts) with the first steps' lanes.
TEST(MultiRate, SecondStepsWithTeamsAndAListFindEveryNeighbour) {
  register_once();
  SceneConfig s = small_split_merge(true, {"performance.lanes_per_particle=4", "performance.substep_lanes=8",
                                           "performance.neighbor_list=64"});
  auto w = World::create(s, Backend::Cpu);
  EXPECT_GT(expect_second_steps_exact(*w, 1000, 1200), 60);
}

// On a second step a slow particle drifts on the velocity of the first step's kick of
// 2 dt (no force is summed for it); the fast ones are integrated with their own forces.
// Mass is exact through the pairs, and the positions all stay at the same time.
TEST(MultiRate, SlowParticlesDriftOnTheSecondStepAndFastOnesAreIntegrated) {
  register_once();
  SceneConfig s = small_split_merge(true);
  auto w = World::create(s, Backend::Cpu);
  while (w->steps() < 702) w->step();
  const FrameSnapshot a = w->snapshot();
  w->step();  // first step (702 % 10 != 0: no decision)
  const FrameSnapshot b = w->snapshot();
  w->step();  // second step
  const FrameSnapshot c = w->snapshot();
  ASSERT_EQ(a.count(), c.count());
  ASSERT_EQ(b.count(), c.count());
  // The first step sorts: a's order is another one (c's is b's, the second step keeps it).
  std::map<int64_t, size_t> in_a;
  for (size_t i = 0; i < a.count(); ++i) in_a[a.id[i]] = i;
  const float dt = float(s.dt);
  int64_t slow_n = 0, slow_kicked = 0, fast_n = 0, fast_changed = 0;
  for (size_t i = 0; i < c.count(); ++i) {
    bool wall = false;  // collisions change the drift; leave those out
    for (int k = 0; k < 3; ++k) {
      const float x = b.position[3 * i + k];
      wall |= x < s.domain_min[k] + 0.5 * s.h() || (x > s.domain_max[k] - 0.5 * s.h() && k != s.up_axis);
    }
    const float px = b.position[3 * i] - 25.6f, pz = b.position[3 * i + 2] - 6.4f;  // the pillar
    wall |= std::sqrt(px * px + pz * pz) < 1.6f + float(s.h());
    if (wall) continue;
    if (slow(b, i)) {
      ++slow_n;
      bool same_v = true;
      for (int k = 0; k < 3; ++k) {
        same_v &= c.velocity[3 * i + k] == b.velocity[3 * i + k];
        EXPECT_NEAR(c.position[3 * i + k], b.position[3 * i + k] + b.velocity[3 * i + k] * dt, 1e-5f);
        // the first step moved it by dt on its new velocity too
        ASSERT_EQ(b.id[i], c.id[i]);
        const size_t ia = in_a.at(b.id[i]);
        EXPECT_NEAR(b.position[3 * i + k], a.position[3 * ia + k] + b.velocity[3 * i + k] * dt, 1e-5f);
      }
      EXPECT_TRUE(same_v) << "slow particle " << c.id[i] << " was kicked on a second step";
      slow_kicked += !same_v;
    } else {
      ++fast_n;
      bool changed = false;
      for (int k = 0; k < 3; ++k) changed |= c.velocity[3 * i + k] != b.velocity[3 * i + k];
      fast_changed += changed;
    }
  }
  EXPECT_GT(slow_n, 1000);
  EXPECT_EQ(slow_kicked, 0);
  EXPECT_GT(fast_n, 100);
  EXPECT_GT(fast_changed, fast_n * 9 / 10) << "fast particles feel gravity and pressure on every step";
  EXPECT_NEAR(total_mass(c), total_mass(a), 1e-6 * total_mass(a));
}

// The two rates against one: the same dam break to 0.6 s, mass exact (splits and merges
// conserve it), the fluid's centre of mass within 1 cm and the front within 5 cm of the
// single-rate run (multi-rate changes the coarse particles' integration error only).
TEST(MultiRate, DamBreakFollowsTheSingleRateRun) {
  register_once();
  FrameSnapshot f[2];
  int64_t splits[2] = {0, 0};
  for (int mr = 0; mr < 2; ++mr) {
    SceneConfig s = small_split_merge(mr == 1);
    auto w = World::create(s, Backend::Cpu);
    const int steps = int(std::lround(0.6 / s.dt));
    for (int k = 0; k < steps; ++k) w->step();
    f[mr] = w->snapshot();
    for (size_t i = 0; i < f[mr].count(); ++i) splits[mr] += f[mr].level[i] == 1;
  }
  double com[2][3] = {}, front[2] = {0, 0}, m[2] = {0, 0};
  for (int mr = 0; mr < 2; ++mr) {
    for (size_t i = 0; i < f[mr].count(); ++i) {
      const double w = double(f[mr].blend[i]) * f[mr].mass[i];
      m[mr] += w;
      for (int k = 0; k < 3; ++k) com[mr][k] += w * f[mr].position[3 * i + k];
      front[mr] = std::max(front[mr], double(f[mr].position[3 * i]));
    }
    for (int k = 0; k < 3; ++k) com[mr][k] /= m[mr];
  }
  EXPECT_NEAR(m[1], m[0], 1e-5 * m[0]) << "mass is the same in both runs";
  // Measured: 3 mm and 5 mm apart (CPU); the bounds leave room for rounding, not for a
  // wrong kick (a missing or doubled one moves the column's fall by decimetres by 0.6 s).
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(com[1][k], com[0][k], 0.01) << "axis " << k << " (m)";
  EXPECT_NEAR(front[1], front[0], 0.05) << "front (m)";
  EXPECT_GT(splits[1], 0);
  std::printf("0.6 s: centre of mass (%.3f %.3f %.3f) single rate, (%.3f %.3f %.3f) multi-rate; front %.3f / %.3f m; "
              "fine particles %lld / %lld\n",
              com[0][0], com[0][1], com[0][2], com[1][0], com[1][1], com[1][2], front[0], front[1],
              (long long)splits[0], (long long)splits[1]);
}

// Bad combinations stop at load or creation, naming the key.
TEST(MultiRate, RefusedWithoutTwoScalesAndWithBlendingHooks) {
  register_once();
  try {
    load_scene(scene_path("scenes/paper/low_res.toml"), {"adaptivity.multi_rate=true"});
    FAIL() << "a single-scale scene must refuse multi_rate";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("multi_rate"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("adaptivity.enabled"), std::string::npos) << e.what();
  }
  SceneConfig s = small_split_merge(true, {"strategies.blending={type=\"orthmann_kolb_2012\"}"});
  try {
    auto w = World::create(s, Backend::Cpu);
    FAIL() << "orthmann_kolb_2012 changes densities every step";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("adaptivity.multi_rate"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cfl_simplified"), std::string::npos) << e.what();
  }
}

// The second step's two paths: the fused force and integration pass (a slow particle's
// finish drifts it) and the separate passes (the force pass skips it, IntegratePass
// drifts it) are the same arithmetic: the same state after 600 steps with splits.
TEST(MultiRate, FusedAndSeparateIntegrationAgree) {
  register_once();
  FrameSnapshot f[2];
  for (int fused = 0; fused < 2; ++fused) {
    SceneConfig s = small_split_merge(true, {std::string("performance.fuse_integrate=") + (fused ? "true" : "false"),
                                             "adaptivity.decide_interval=5"});
    auto w = World::create(s, Backend::Cpu);
    for (int k = 0; k < 600; ++k) w->step();
    f[fused] = w->snapshot();
  }
  ASSERT_EQ(f[0].count(), f[1].count());
  int64_t fine = 0;
  double dx = 0;
  for (size_t i = 0; i < f[0].count(); ++i) {
    ASSERT_EQ(f[0].id[i], f[1].id[i]);
    fine += f[0].level[i] == 1;
    for (int k = 0; k < 3; ++k) dx = std::max(dx, double(std::fabs(f[0].position[3 * i + k] - f[1].position[3 * i + k])));
  }
  EXPECT_GT(fine, 0);
  EXPECT_EQ(dx, 0.0) << "max |dx| between the fused and the separate passes (m): the CPU's arithmetic is the same";
}

// The first step of a pair: from the same state (a single-rate run's, restored into a
// multi-rate world at step 642, which decides nothing), a slow particle's velocity change
// is twice that of the single-rate step (a kick of 2 dt with the same forces), a fast
// particle's the same bit for bit.
TEST(MultiRate, FirstStepKicksSlowParticlesByTwoDt) {
  register_once();
  auto single = World::create(small_split_merge(false), Backend::Cpu);
  while (single->steps() < 642) single->step();  // splits and blending under way
  const WorldState state = single->save_state();
  const FrameSnapshot f0 = single->snapshot();
  auto multi = World::create(small_split_merge(true), Backend::Cpu);
  multi->restore_state(state);
  single->step();
  multi->step();
  const FrameSnapshot a = single->snapshot(), b = multi->snapshot();
  ASSERT_EQ(a.count(), b.count());
  ASSERT_EQ(f0.count(), a.count());
  std::map<int64_t, size_t> in0;
  for (size_t i = 0; i < f0.count(); ++i) in0[f0.id[i]] = i;
  const float dt = float(small_split_merge(true).dt);
  int64_t slow_n = 0, fast_n = 0, slow_bad = 0, fast_bad = 0;
  for (size_t i = 0; i < a.count(); ++i) {
    ASSERT_EQ(a.id[i], b.id[i]) << "the same sort";
    const size_t k0 = in0.at(a.id[i]);
    const bool is_slow = rate_slow(f0.level[k0], f0.state[k0]);
    double dva = 0, dvb = 0, err = 0;
    for (int k = 0; k < 3; ++k) {
      const double va = a.velocity[3 * i + k] - f0.velocity[3 * k0 + k];
      const double vb = b.velocity[3 * i + k] - f0.velocity[3 * k0 + k];
      dva += va * va, dvb += vb * vb;
      err = std::max(err, std::fabs(vb - (is_slow ? 2.0 : 1.0) * va));
    }
    if (std::sqrt(dvb) > 0.9 * 0.06 * f0.h[k0] / (is_slow ? 2 * dt : dt)) continue;  // Eq. 10's cap may bind
    const double tol = 1e-5 * (1.0 + std::sqrt(dva));
    if (is_slow) {
      ++slow_n;
      slow_bad += err > tol;
    } else {
      ++fast_n;
      fast_bad += err != 0.0;
    }
  }
  EXPECT_GT(slow_n, 1000);
  EXPECT_GT(fast_n, 100);
  EXPECT_EQ(slow_bad, 0) << "slow particles whose velocity change is not twice the single-rate step's";
  EXPECT_EQ(fast_bad, 0) << "fast particles whose velocity change differs from the single-rate step's";
}

// A checkpoint taken after a first step that made no decision resumes with the second
// step that keeps the sort: the resumed run is the uninterrupted one bit for bit.
TEST(MultiRate, ResumeAfterAFirstStepIsBitIdentical) {
  register_once();
  SceneConfig s = small_split_merge(true, {"adaptivity.delta_lambda=0.03"});
  auto w = World::create(s, Backend::Cpu);
  while (w->steps() < 703) w->step();  // 702 % 10 and 703 % 10 != 0: step 702 decided nothing
  const WorldState state = w->save_state();
  auto r = World::create(s, Backend::Cpu);
  r->restore_state(state);
  for (int k = 0; k < 60; ++k) {  // across decisions and sorts
    w->step();
    r->step();
    if (k == 0) {  // the second step after the resume searches with the saved skin
      const World::SubstepSkin a = w->substep_skin(), b = r->substep_skin();
      EXPECT_GT(a.measured[0], 0.f);
      for (int l = 0; l < 2; ++l) EXPECT_EQ(a.measured[l], b.measured[l]) << "grid " << l;
    }
  }
  const FrameSnapshot a = w->snapshot(), b = r->snapshot();
  ASSERT_EQ(a.count(), b.count());
  int64_t fine = 0;
  for (size_t i = 0; i < a.count(); ++i) {
    ASSERT_EQ(a.id[i], b.id[i]);
    fine += a.level[i] == 1;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(a.position[3 * i + k], b.position[3 * i + k]) << "particle " << a.id[i];
      ASSERT_EQ(a.velocity[3 * i + k], b.velocity[3 * i + k]) << "particle " << a.id[i];
    }
    ASSERT_EQ(a.density[i], b.density[i]) << "particle " << a.id[i];
  }
  EXPECT_GT(fine, 100);
}

// A checkpoint without the packed positions of the sort (written before they were saved)
// resumes the second step with the bound 2 alpha h_l as its skin: every neighbour is still
// found (the same counts as the uninterrupted run's), and the state is the same to
// rounding.
TEST(MultiRate, ResumeWithoutTheSortsPositionsSearchesWithTheBound) {
  register_once();
  SceneConfig s = small_split_merge(true, {"adaptivity.delta_lambda=0.03"});
  auto w = World::create(s, Backend::Cpu);
  while (w->steps() < 703) w->step();
  WorldState state = w->save_state();
  const size_t before = state.internal.size();
  const auto is_posh = [](const StateArray& a) { return a.name == "posh"; };
  state.internal.erase(std::remove_if(state.internal.begin(), state.internal.end(), is_posh), state.internal.end());
  ASSERT_EQ(state.internal.size() + 1, before) << "a checkpoint after a first step saves the sort's positions";
  // Saved again before it steps, the restored world has no sort's positions to save: its
  // packed positions are stale (in a world that ran before the restore, near the
  // checkpoint's, so they would pass for the sort's and give too small a skin).
  auto r = World::create(s, Backend::Cpu);
  r->restore_state(state);
  const WorldState again = r->save_state();
  EXPECT_TRUE(std::none_of(again.internal.begin(), again.internal.end(), is_posh))
      << "a world restored without the sort's positions saved its own stale ones";
  w->step();
  r->step();
  const World::SubstepSkin bound = r->substep_skin();
  for (int l = 0; l < 2; ++l) EXPECT_EQ(bound.measured[l], bound.bound[l]) << "grid " << l;
  const FrameSnapshot a = w->snapshot(), b = r->snapshot();
  ASSERT_EQ(a.count(), b.count());
  int64_t differ = 0;
  for (size_t i = 0; i < a.count(); ++i) {
    ASSERT_EQ(a.id[i], b.id[i]);
    EXPECT_EQ(a.neighbors[i], b.neighbors[i]) << "particle " << a.id[i];
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(a.position[3 * i + k], b.position[3 * i + k], 1e-5f) << "particle " << a.id[i];
      differ += a.velocity[3 * i + k] != b.velocity[3 * i + k];
    }
  }
  std::printf("%lld velocity components of %zu particles differ in rounding\n", (long long)differ, a.count());
}

// The skin a second step searches with is the largest move since the first step's sort of
// a particle of each level: measured from snapshots before and after the first step (the
// sort does not change positions), it must match what the world measured, and stay under
// the bound of Eq. 10 (2 alpha h_l), which the searches used before the skin was measured.
TEST(MultiRate, SkinIsTheLargestMoveSinceTheSort) {
  register_once();
  SceneConfig s = small_split_merge(true);
  auto w = World::create(s, Backend::Cpu);
  while (w->steps() < 1000) w->step();
  int pairs = 0;
  double ratio[2] = {0, 0};
  while (w->steps() < 1200) {
    const int64_t k = s.adaptivity.decide_interval;
    const bool decides = w->steps() % k == 0 || (w->steps() + 1) % k == 0;
    const FrameSnapshot a = w->snapshot();
    w->step();
    const FrameSnapshot b = w->snapshot();
    w->step();
    if (decides) continue;  // the second step sorts: no skin
    std::map<int64_t, size_t> in_a;
    for (size_t i = 0; i < a.count(); ++i) in_a[a.id[i]] = i;
    float most[2] = {0.f, 0.f};
    for (size_t i = 0; i < b.count(); ++i) {
      const size_t j = in_a.at(b.id[i]);
      float d2 = 0.f;
      for (int c = 0; c < 3; ++c) {
        const float d = b.position[3 * i + c] - a.position[3 * j + c];
        d2 += d * d;
      }
      most[b.level[i]] = std::max(most[b.level[i]], std::sqrt(d2));
    }
    const World::SubstepSkin skin = w->substep_skin();
    for (int l = 0; l < 2; ++l) {
      // (SkinPackPass raises each move by 1e-4 of itself.)
      EXPECT_NEAR(skin.measured[l], most[l] * 1.0001f, 1e-6f * most[l] + 1e-9f) << "grid " << l << ", step " << w->steps();
      EXPECT_LT(skin.measured[l], skin.bound[l]) << "grid " << l << ", step " << w->steps();
      ratio[l] = std::max(ratio[l], double(skin.measured[l] / skin.bound[l]));
    }
    EXPECT_GT(most[0], 0.f);
    ++pairs;
  }
  EXPECT_GT(pairs, 50);
  std::printf("largest measured skin over %d pairs: %.3f (level 0) and %.3f (level 1) of the bound 2 alpha h_l\n",
              pairs, ratio[0], ratio[1]);
}

// A particle that has run away (here moved 1 km between the sort and the second step, as
// a blown-up state would) counts as a move of the bound 2 alpha h_l: the skin, which
// every fast particle's searches widen by, does not grow to the whole grid.
TEST(MultiRate, ARunawayParticleRaisesTheSkinToTheBoundOnly) {
  register_once();
  SceneConfig s = small_split_merge(true);
  auto w = World::create(s, Backend::Cpu);
  while (w->steps() < 703) w->step();  // after a first step that decided nothing
  WorldState state = w->save_state();
  ASSERT_EQ(state.fields[0].name, "position");
  float* x = reinterpret_cast<float*>(state.fields[0].bytes.data());
  x[1] += 1000.f;  // particle 0, along y
  auto r = World::create(s, Backend::Cpu);
  r->restore_state(state);
  r->step();
  const World::SubstepSkin k = r->substep_skin();
  EXPECT_TRUE(k.measured[0] == k.bound[0] || k.measured[1] == k.bound[1])
      << "measured " << k.measured[0] << " / " << k.measured[1] << ", bound " << k.bound[0] << " / " << k.bound[1];
  EXPECT_GT(k.bound[0], 0.f);
}
