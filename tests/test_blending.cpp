// The two blending schemes side by side (CPU backend): parameters of
// orthmann_kolb_2012, mass and momentum across a split and a merge under it, the peak
// density deviation while the upper half of a resting column is split (against
// cfl_simplified at the same dt), and the largest stable dt of a small split-and-merge
// dam break (a sweep over time.cfl_number) for both schemes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/config/scene.h"
#include "core/exec/cpu_exec.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/blending/blend_orthmann_kolb_2012.h"
#include "strategies/builtin.h"
#include "tests/scale_change_checks.h"

using namespace sph;

namespace {

Params params(const std::string& toml) { return Params(parse_toml(toml, "test.toml"), "", "test.toml"); }

// Splits default low-resolution particles above y_split once step >= split_after; marks
// default high-resolution particles for merging once step >= merge_after.
class RegionSplit final : public SplitCriterion {
 public:
  explicit RegionSplit(const Params& p)
      : m_y(p.get_double("y_split", 1e9)), m_merge_after(p.get_int("merge_after", 1 << 30)),
        m_split_after(p.get_int("split_after", 0)) {}
  const char* id() const override { return "test_region_blend"; }
  bool needs_surface() const override { return false; }
  void decide(const StrategyContext& c) override {
    int n = *c.live;
    for (int i = 0; i < n; ++i) {
      int8_t d = kDecideNone;
      if (c.P.state[i] == kStateDefault) {
        if (c.P.level[i] == 0 && c.P.pos[i].y > m_y && c.step >= m_split_after && c.step < m_merge_after)
          d = kDecideSplit;
        if (c.P.level[i] == 1 && c.step >= m_merge_after) d = kDecideMerge;
      }
      c.decision[i] = d;
    }
  }

 private:
  double m_y;
  int64_t m_merge_after, m_split_after;
};

void register_test_strategy() {
  static bool done = false;
  if (done) return;
  done = true;
  register_builtin_strategies(StrategyRegistry::global());
  StrategyRegistry::global().add_split("test_region_blend", Backend::Cpu,
                                       [](const Params& p) { return std::make_unique<RegionSplit>(p); });
}

std::string scene_path(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

std::vector<std::string> column(const std::string& blending, double y_split, int64_t split_after,
                                int64_t merge_after) {
  return {"resolution.spacing=0.02",
          "adaptivity.enabled=true",
          "adaptivity.capacity_factor=8",
          "strategies.split.type=\"test_region_blend\"",
          "strategies.split.y_split=" + std::to_string(y_split),
          "strategies.split.split_after=" + std::to_string(split_after),
          "strategies.split.merge_after=" + std::to_string(merge_after),
          "strategies.blending.type=\"" + blending + "\""};
}

double blended_mass(const FrameSnapshot& f) {
  double m = 0;
  for (size_t i = 0; i < f.count(); ++i) m += double(f.blend[i]) * f.mass[i];
  return m;
}

}  // namespace

// ---------------------------------------------------------------- parameters

TEST(OrthmannKolb, BlendIntervalInStepsOrSecondsAndStrictParameters) {
  SphConsts C{};
  C.dt = 1e-3f;
  float dl = 0.02f;
  OrthmannKolb2012<CpuExec> def(params(""));
  def.configure(C, dl);
  EXPECT_FLOAT_EQ(dl, 0.02f) << "no interval given: adaptivity.delta_lambda";
  EXPECT_EQ(C.vel_alpha, 0.f) << "no Eq. 10 limit by default";
  EXPECT_EQ(def.velocity_blend(), 1.f);
  OrthmannKolb2012<CpuExec> steps(params("blend_steps = 25\nvelocity_blend = 0.5\nalpha = 0.1\n"));
  steps.configure(C, dl);
  EXPECT_FLOAT_EQ(dl, 0.04f);
  EXPECT_FLOAT_EQ(C.vel_alpha, 0.1f);
  EXPECT_EQ(steps.velocity_blend(), 0.5f);
  dl = 0.02f;
  OrthmannKolb2012<CpuExec> secs(params("blend_time = 0.1\n"));
  secs.configure(C, dl);
  EXPECT_NEAR(dl, 0.01f, 1e-7f);
  auto expect_error = [](const std::string& toml, const std::string& key) {
    try {
      OrthmannKolb2012<CpuExec> b(params(toml));
      SphConsts c{};
      c.dt = 1e-3f;
      float d = 0.02f;
      b.configure(c, d);
      ADD_FAILURE() << "no error for: " << toml;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  expect_error("blend_steps = 0\n", "blend_steps");
  expect_error("blend_steps = 2.5\n", "blend_steps");
  expect_error("blend_time = 0.0\n", "blend_time");
  expect_error("blend_time = -1.0\n", "blend_time");
  expect_error("blend_time = 0.0001\n", "blend_time");  // shorter than one step
  expect_error("blend_time = 0.0001\n", "blend_time = 0.0001 s");  // the numbers as written, not "0.000100"
  expect_error("blend_time = 0.0001\n", "or give the blend as blend_steps");  // and what to change
  expect_error("blend_steps = 10\nblend_time = 0.1\n", "blend_time");
  expect_error("velocity_blend = 1.5\n", "velocity_blend");
  expect_error("alpha = -0.1\n", "alpha");
}

// ---------------------------------------------------------------- conservation

TEST(OrthmannKolb, SplitAndMergeConserveMassAndMomentum) {
  register_test_strategy();
  // Split the upper half at step 0, merge everything back from step 60 on.
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), column("orthmann_kolb_2012", 0.15, 0, 60));
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  const double m0 = blended_mass(w->snapshot());
  w->step();  // split at the end of step 0
  FrameSnapshot f1 = w->snapshot();
  ASSERT_GT(test::expect_split_conserves(f1), 0);
  EXPECT_NEAR(blended_mass(f1), m0, 1e-9 * m0);
  // Through the blend interval the blended mass sum Lambda_i m_i stays constant.
  for (int k = 1; k < 60; ++k) {
    w->step();
    EXPECT_NEAR(blended_mass(w->snapshot()), m0, 1e-5 * m0) << "step " << k;
  }
  w->step();  // step 60: merge
  FrameSnapshot f = w->snapshot();
  WorldStats st = w->stats();
  ASSERT_GT(st.merges, 0) << "no cell merged";
  test::expect_merge_conserves(f, st.merges);
  EXPECT_NEAR(blended_mass(f), m0, 1e-5 * m0);
  // The registered state is carried through the merge: a new particle's ok_rho_old (the
  // creation density of Orthmann and Kolb's insert particles) is the average of its eight
  // children's, each of which held its own density (OkCommitPass), so it lies near rho0 in
  // this resting column, and equals the new particle's density (the same children's
  // densities, averaged the same way). A field that was not carried would read 0 (a new slot).
  const WorldState ws = w->save_state();
  auto field = [&](const char* name) -> const StateArray& {
    for (const StateArray& a : ws.fields)
      if (a.name == name) return a;
    throw std::runtime_error(std::string("no field ") + name);
  };
  const StateArray &ro = field("ok_rho_old"), &rh = field("density"), &lv = field("level"), &stt = field("state");
  const float* rho_old = reinterpret_cast<const float*>(ro.bytes.data());
  const float* rho = reinterpret_cast<const float*>(rh.bytes.data());
  int64_t checked = 0;
  for (size_t i = 0; i < lv.count(); ++i)
    if (int8_t(lv.bytes[i]) == 0 && int8_t(stt.bytes[i]) == kStateInsert) {
      ++checked;
      EXPECT_NEAR(rho_old[i], 1000.f, 100.f) << "new particle at index " << i;
      EXPECT_FLOAT_EQ(rho_old[i], rho[i]) << "new particle at index " << i;
    }
  EXPECT_EQ(checked, st.merges);
}

// ---------------------------------------------------------------- resting column

namespace {

struct Deviation {
  double peak = 0;       // max over the transition of max_i |rho_i - rho0| / rho0 (interior)
  double peak_new = 0;   // the same over particles in state insert only
  double mean_new = 0;   // mean |rho_i - rho0| / rho0 over insert particles and steps
  double vrms_end = 0;   // rms speed at the end of the transition
  int64_t children = 0;
};

// Settles the column 0.2 s at low resolution, splits every particle above 0.15 m and
// follows the 50-step transition (plus 10 steps). Interior: more than two low-resolution
// spacings below the settled free surface (the surface itself is under-dense in SPH
// whatever the scheme).
Deviation column_transition(const std::string& blending, const std::vector<std::string>& extra = {}) {
  SceneConfig probe = load_scene(scene_path("scenes/tests/resting_column.toml"), column(blending, 0.15, 0, 1 << 30));
  const int settle = int(0.2 / probe.dt);  // the same low-resolution history for every scheme
  auto sets = column(blending, 0.15, settle, 1 << 30);
  for (const auto& e : extra) sets.push_back(e);
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), sets);
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  for (int k = 0; k < settle; ++k) w->step();
  FrameSnapshot f0 = w->snapshot();
  double top = 0;
  for (size_t i = 0; i < f0.count(); ++i) top = std::max(top, double(f0.position[3 * i + 1]));
  const double y_max = top - 2.0 * s.spacing;
  Deviation d;
  double sum_new = 0;
  int64_t n_new = 0;
  for (int k = 0; k < 60; ++k) {
    w->step();
    FrameSnapshot f = w->snapshot();
    for (size_t i = 0; i < f.count(); ++i) {
      if (f.position[3 * i + 1] > y_max) continue;
      double e = std::fabs(double(f.density[i]) - s.rho0) / s.rho0;
      d.peak = std::max(d.peak, e);
      if (f.state[i] == kStateInsert) {
        d.peak_new = std::max(d.peak_new, e);
        sum_new += e;
        ++n_new;
      }
    }
    if (k == 59) {
      double v2 = 0;
      for (size_t i = 0; i < f.count(); ++i)
        for (int a = 0; a < 3; ++a) v2 += double(f.velocity[3 * i + a]) * f.velocity[3 * i + a];
      d.vrms_end = std::sqrt(v2 / double(f.count()));
      for (size_t i = 0; i < f.count(); ++i) d.children += f.level[i] == 1;
    }
  }
  d.mean_new = n_new ? sum_new / double(n_new) : 0;
  std::printf("%-40s dt %.3g s: peak |drho|/rho0 %.4f (insert particles: peak %.4f, mean %.4f), "
              "rms speed after 60 steps %.4f m/s, %lld children\n",
              (blending + (extra.empty() ? "" : " " + extra[0])).c_str(), s.dt, d.peak, d.peak_new, d.mean_new,
              d.vrms_end, (long long)d.children);
  return d;
}

}  // namespace

TEST(OrthmannKolb, RestingColumnSplitHasLowerPeakDensityDeviationThanCflSimplified) {
  register_test_strategy();
  Deviation ok = column_transition("orthmann_kolb_2012");
  Deviation cfl = column_transition("cfl_simplified");
  Deviation cfl_tuned = column_transition("cfl_simplified", {"strategies.blending.alpha=0.002"});
  ASSERT_GT(ok.children, 0);
  ASSERT_GT(cfl.children, 0);
  EXPECT_LT(ok.peak, cfl.peak) << "orthmann_kolb_2012 " << ok.peak << " vs cfl_simplified " << cfl.peak;
  EXPECT_LT(ok.peak, cfl_tuned.peak) << "orthmann_kolb_2012 " << ok.peak << " vs cfl_simplified alpha 0.002 "
                                     << cfl_tuned.peak;
  EXPECT_LT(ok.mean_new, cfl.mean_new);
}

// ---------------------------------------------------------------- stable dt

namespace {

// A small dam break (a = 0.2 m at dx_L = 0.02 m) with splitting at the surface and
// merging inside (surface_only + center_of_mass, decisions every 10 steps), run 0.25 s.
// Stable, checked at every step: every particle finite and inside the tank, speed below
// 3 sqrt(2 g a) = 5.9 m/s, and no particle compressed by more than 30% for more than 10
// steps in a row. Single particles do spike past 30% for a few steps: at every step of
// cfl_simplified at alpha 0.06, cfl_number 0.4 (34th session), 13 steps above 30% at both
// cells of h and h / 2, up to 99%, never more than 4 in a row; at cells of h / 2 each was
// a child of a split near the floor in its first blending steps (Lambda 0.02-0.08, 4-8 mm
// from its nearest neighbour, its speed held at the Eq. 10 cap; bench/RESULTS.md, 34th
// session). Sampling every 25th step, as this test did before, caught such a spike or not
// by the phase of the sampling: 8 of the 25 phases would have called the run at cells of h
// unstable.
struct StableRun {
  bool ok = true;
  double dt = 0;
  WorldStats last;
  double peak_compression = 0;
  int longest_spike = 0;  // steps in a row with a particle compressed by more than 30%
};
StableRun dam_break_stable(const std::string& blending, const std::vector<std::string>& extra, double cfl) {
  std::vector<std::string> sets = {"resolution.spacing=0.02", "time.cfl_number=" + std::to_string(cfl),
                                   "adaptivity.enabled=true", "adaptivity.capacity_factor=8",
                                   "adaptivity.decide_interval=10", "strategies.split={type=\"surface_only\"}",
                                   "strategies.surface.type=\"center_of_mass\"",
                                   "strategies.blending.type=\"" + blending + "\""};
  sets.insert(sets.end(), extra.begin(), extra.end());
  SceneConfig s = load_scene(scene_path("scenes/tests/dam_break_small.toml"), sets);
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  StableRun r;
  r.dt = s.dt;
  const int steps = int(0.25 / s.dt);
  const double vmax = 3.0 * std::sqrt(2.0 * 9.81 * 0.2);
  int spike = 0;
  for (int k = 0; k < steps && r.ok; ++k) {
    w->step();
    const WorldStats st = w->stats();
    r.last = st;
    r.peak_compression = std::max(r.peak_compression, st.max_density_error);
    spike = st.max_density_error < 0.3 ? 0 : spike + 1;
    r.longest_spike = std::max(r.longest_spike, spike);
    if (!std::isfinite(st.max_speed) || st.max_speed > vmax || !std::isfinite(st.max_density_error) || spike > 10)
      r.ok = false;
  }
  if (r.ok) {
    FrameSnapshot f = w->snapshot();
    for (size_t i = 0; i < f.count() && r.ok; ++i)
      for (int a = 0; a < 3; ++a) {
        double x = f.position[3 * i + a];
        if (!std::isfinite(x) || x < s.domain_min[a] - 1e-4 || x > s.domain_max[a] + 1e-4) r.ok = false;
      }
  }
  return r;
}

}  // namespace

TEST(OrthmannKolb, LargestStableDtOfSplitMergeDamBreakAtLeastCflSimplified) {
  register_test_strategy();
  // The sweep ends at cfl_number = 1, the largest step the configuration accepts (time.dt
  // is held to the acoustic bound). Measured here (34th session, every step checked, cells
  // of h / 2): cfl_simplified at its default alpha = 0.5 is unstable already at 0.4 (7.9 m/s),
  // at the paper scenes' alpha = 0.06 stable to 1.0 but with single particles compressed
  // by 60-87% for 3-4 steps at a time; orthmann_kolb_2012 is stable to 1.0 at its defaults,
  // its peak compression 12-17%. So the comparison meets the ceiling: what is asserted is
  // that Orthmann-Kolb is stable over the whole accepted range, hence at least as far as
  // the better cfl_simplified, and that it never lets a particle past 30% compression.
  // The spikes were children placed next to a coarse neighbour (docs/physics.md,
  // "Children next to coarse neighbours"); with adaptivity.split_clearance = 0.5 (35th session) cfl_simplified at
  // alpha 0.06 peaked at 9-13% over 0.4-1.0 on this machine (60-87% without), and is
  // asserted never to pass 30% either.
  const double cfls[] = {0.4, 0.6, 0.8, 1.0};
  double best[4] = {0, 0, 0, 0}, dt_ceiling = 0;
  const char* ids[4] = {"cfl_simplified", "cfl_simplified", "orthmann_kolb_2012", "cfl_simplified"};
  const std::vector<std::string> extra[4] = {{},
                                             {"strategies.blending.alpha=0.06"},
                                             {},
                                             {"strategies.blending.alpha=0.06", "adaptivity.split_clearance=0.5"}};
  const char* label[4] = {"", "alpha=0.06", "", "alpha=0.06 split_clearance=0.5"};
  for (int b = 0; b < 4; ++b) {
    for (double c : cfls) {
      const StableRun r = dam_break_stable(ids[b], extra[b], c);
      dt_ceiling = std::max(dt_ceiling, r.dt);
      std::printf("%-20s %-32s cfl_number %.2f dt %.3g s: %s (max speed %.3f m/s at the end, peak compression %.4f, "
                  "%d steps in a row above 30%%, %lld splits, %lld merges)\n",
                  ids[b], label[b], c, r.dt, r.ok ? "stable" : "UNSTABLE", r.last.max_speed, r.peak_compression,
                  r.longest_spike, (long long)r.last.splits, (long long)r.last.merges);
      if (!r.ok) break;
      EXPECT_GT(r.last.splits, 0) << "the criterion must split for the sweep to mean anything";
      if (b >= 2)
        EXPECT_EQ(r.longest_spike, 0) << ids[b] << " " << label[b] << " let a particle past 30% compression (peak "
                                      << r.peak_compression << ") at cfl_number " << c;
      best[b] = r.dt;
    }
  }
  EXPECT_EQ(best[3], dt_ceiling) << "cfl_simplified with split_clearance 0.5 is not stable up to cfl_number = 1";
  std::printf("largest stable dt: cfl_simplified %.3g s (alpha 0.5), %.3g s (alpha 0.06); orthmann_kolb_2012 %.3g s\n",
              best[0], best[1], best[2]);
  const double baseline = std::max(best[0], best[1]);
  EXPECT_GT(baseline, 0.0) << "cfl_simplified unstable even at the acoustic step";
  EXPECT_GE(best[2], baseline);
  EXPECT_EQ(best[2], dt_ceiling) << "orthmann_kolb_2012 is not stable up to cfl_number = 1";
}
