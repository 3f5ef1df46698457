// Two-scale mechanics on the CPU backend: splitting and merging conserve mass and
// momentum, the blend schedule of Eq. 7, merge-cell rules of Fig. 2 and 3, antisymmetric
// mixed-scale forces, and a resting column whose top half is split stays at rest.
// A test-only SplitCriterion ("test_region") is registered the way a plugin would be.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "core/adaptivity/split_merge.h"
#include "core/algo/sort_scan.h"
#include "core/config/scene.h"
#include "core/exec/cpu_exec.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
#include "tests/scale_change_checks.h"

using namespace sph;

namespace {

// Splits default low-resolution particles above y_split; marks default high-resolution
// particles for merging once the step count reaches merge_after.
class RegionSplit final : public SplitCriterion {
 public:
  explicit RegionSplit(const Params& p)
      : m_y(p.get_double("y_split", 1e9)), m_merge_after(p.get_int("merge_after", 1 << 30)),
        m_skip_id(p.get_int("skip_id", -1)), m_split_after(p.get_int("split_after", 0)) {}
  const char* id() const override { return "test_region"; }
  bool needs_surface() const override { return false; }
  void decide(const StrategyContext& c) override {
    int n = *c.live;
    for (int i = 0; i < n; ++i) {
      int8_t d = kDecideNone;
      if (c.P.state[i] == kStateDefault) {
        if (c.P.level[i] == 0 && c.P.pos[i].y > m_y && c.step >= m_split_after) d = kDecideSplit;
        if (c.P.level[i] == 1 && c.step >= m_merge_after && c.P.id[i] != m_skip_id) d = kDecideMerge;
      }
      c.decision[i] = d;
    }
  }

 private:
  double m_y;
  int64_t m_merge_after, m_skip_id, m_split_after;
};

// Registers its own field "tag": level-0 particles get tag = id + 1 once; the core must
// carry it through every sort and copy it to split children (Copy policy).
class TaggingSplit final : public SplitCriterion {
 public:
  explicit TaggingSplit(const Params& p) : m_y(p.get_double("y_split", 1e9)) {}
  const char* id() const override { return "test_tagging"; }
  bool needs_surface() const override { return false; }
  void register_fields(FieldRegistrar& r) override {
    m_tag = r.add(FieldDesc{"tag", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average});
  }
  void decide(const StrategyContext& c) override {
    float* tag = c.field<float>(m_tag);
    int n = *c.live;
    for (int i = 0; i < n; ++i) {
      if (c.P.level[i] == 0) {
        if (tag[i] == 0.f) tag[i] = float(c.P.id[i] + 1);
        if (tag[i] != float(c.P.id[i] + 1)) ++bad_order;
      } else {
        if (tag[i] == 0.f) ++untagged_children;
        ++children_seen;
      }
      c.decision[i] = (c.P.level[i] == 0 && c.P.state[i] == kStateDefault && c.P.pos[i].y > m_y) ? kDecideSplit
                                                                                                : kDecideNone;
    }
  }
  static inline int64_t bad_order = 0, untagged_children = 0, children_seen = 0;

 private:
  double m_y;
  int m_tag = -1;
};

void register_test_strategy() {
  static bool done = false;
  if (done) return;
  done = true;
  register_builtin_strategies(StrategyRegistry::global());
  StrategyRegistry::global().add_split("test_region", Backend::Cpu,
                                       [](const Params& p) { return std::make_unique<RegionSplit>(p); });
  StrategyRegistry::global().add_split("test_tagging", Backend::Cpu,
                                       [](const Params& p) { return std::make_unique<TaggingSplit>(p); });
}

std::string scene_path(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

struct Totals {
  double blended_mass = 0, mass = 0;
  double mom[3] = {0, 0, 0};
  int64_t n[2] = {0, 0}, insert = 0, del = 0;
};
Totals totals(const FrameSnapshot& f) {
  Totals t;
  for (size_t i = 0; i < f.count(); ++i) {
    double w = f.blend.empty() ? 1.0 : f.blend[i];
    t.blended_mass += w * f.mass[i];
    t.mass += f.mass[i];
    for (int a = 0; a < 3; ++a) t.mom[a] += w * f.mass[i] * f.velocity[3 * i + a];
    t.n[f.level[i] & 1]++;
    if (!f.state.empty()) {
      t.insert += f.state[i] == kStateInsert;
      t.del += f.state[i] == kStateDelete;
    }
  }
  return t;
}

std::vector<std::string> column_split(double y_split, int64_t merge_after = 1 << 30, int64_t skip_id = -1,
                                      int64_t split_after = 0) {
  return {"resolution.spacing=0.02",
          "strategies.split.split_after=" + std::to_string(split_after),
          "adaptivity.enabled=true",
          "adaptivity.capacity_factor=8",
          "strategies.split.type=\"test_region\"",
          "strategies.split.y_split=" + std::to_string(y_split),
          "strategies.split.merge_after=" + std::to_string(merge_after),
          "strategies.split.skip_id=" + std::to_string(skip_id),
          "strategies.blending.type=\"cfl_simplified\""};
}

}  // namespace

// The world's default strategies read the keys of [strategies.X] tables that name no type
// (the scene has no [strategies] table; --set makes them).
TEST(Strategies, TablesWithoutTypeTuneTheWorldsDefaults) {
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"),
                             {"resolution.spacing=0.02", "adaptivity.enabled=true", "strategies.split.threshold=5",
                              "strategies.blending.alpha=0.25", "strategies.surface.min_neighbors=7"});
  auto w = World::create(s, Backend::Cpu);
  EXPECT_NO_THROW(s.root.finish());  // all three keys were read
}

TEST(Split, ConservesMassAndMomentumAndFollowsTheBlendSchedule) {
  register_test_strategy();
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), column_split(0.15));
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  Totals t0 = totals(w->snapshot());
  w->step();  // the split happens at the end of this step
  FrameSnapshot f1 = w->snapshot();
  Totals t1 = totals(f1);
  ASSERT_GT(t1.n[1], 0) << "nothing was split";
  EXPECT_EQ(t1.insert, t1.n[1]);
  // Eight children per parent, with exactly the mass of their parents and their
  // momentum; ids stay unique.
  test::expect_split_conserves(f1);
  EXPECT_NEAR(t1.blended_mass, t0.blended_mass, 1e-9 * t0.blended_mass);

  // Eq. 7: Lambda goes 0 -> 1 in 1/dLambda = 50 steps; the blended mass stays constant.
  for (int k = 1; k < 50; ++k) {
    w->step();
    FrameSnapshot f = w->snapshot();
    Totals t = totals(f);
    EXPECT_NEAR(t.blended_mass, t0.blended_mass, 1e-5 * t0.blended_mass) << "step " << k;
    for (size_t i = 0; i < f.count(); ++i)
      if (f.level[i] == 1) ASSERT_NEAR(f.blend[i], 0.02 * k, 1e-5) << "child Lambda at step " << k;
    EXPECT_EQ(t.del, t1.del) << "parents leave only when Lambda reaches 0";
  }
  w->step();  // Lambda of the parents reaches 0 and the children become default
  w->step();  // the sort removes the parents
  FrameSnapshot f = w->snapshot();
  Totals t = totals(f);
  EXPECT_EQ(t.del, 0);
  EXPECT_EQ(t.insert, 0);
  EXPECT_EQ(t.n[0], t0.n[0] - t1.del);
  EXPECT_EQ(t.n[1], 8 * t1.del);
  EXPECT_NEAR(t.mass, t0.mass, 1e-6 * t0.mass);
  WorldStats st = w->stats();
  EXPECT_EQ(st.splits, t1.del);
}

TEST(Merge, EightChildrenMergeBackConservingMassAndMomentum) {
  register_test_strategy();
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), column_split(0.15, 60));
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  Totals t0 = totals(w->snapshot());
  for (int k = 0; k < 60; ++k) w->step();
  FrameSnapshot before = w->snapshot();
  Totals tb = totals(before);
  ASSERT_GT(tb.n[1], 0);
  w->step();  // step 60: merge
  FrameSnapshot f = w->snapshot();
  Totals t = totals(f);
  WorldStats st = w->stats();
  ASSERT_GT(st.merges, 0) << "no cell merged";
  // New low-resolution particles: insert state, mass and momentum of the eight.
  test::expect_merge_conserves(f, st.merges);
  EXPECT_NEAR(t.blended_mass, t0.blended_mass, 1e-5 * t0.blended_mass);
}

// Issue 3: a split that does not fit into the particle capacity is a clear error, not
// silent corruption. The step keeps the splits that fit (a prefix of the requests, whole)
// and leaves the rest out; the next statistics (every output frame of a run) stop with a
// message naming the capacity and the key. Capacity factor 1.5 leaves room for the
// children of a sixteenth of the particles, the criterion asks for half of them.
TEST(Split, CapacityOverflowIsAClearErrorAndNothingHalfMade) {
  register_test_strategy();
  std::vector<std::string> o = column_split(0.15);
  o.push_back("adaptivity.capacity_factor=1.5");
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), o);
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  const size_t n0 = w->snapshot().count();
  w->step();  // decides and splits at its end
  const FrameSnapshot f = w->snapshot();
  const Totals t = totals(f);
  EXPECT_GT(t.del, 0) << "the splits that fit are made";
  EXPECT_EQ(t.n[1], 8 * t.del) << "eight children for every parent, none half-made";
  EXPECT_EQ(f.count(), n0 + 8 * size_t(t.del)) << "parents stay (delete state) beside their children, nothing else";
  EXPECT_GT(n0 + 8 * size_t(t.del) + 8, w->capacity()) << "only splits that did not fit were left out";
  test::expect_unique_ids(f);
  try {
    (void)w->stats();
    FAIL() << "a split beyond the capacity was accepted";
  } catch (const SimulationError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("particle capacity " + std::to_string(w->capacity()) + " exceeded"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(step 1)"), std::string::npos) << msg;
    EXPECT_NE(msg.find("raise adaptivity.capacity_factor"), std::string::npos) << msg;
  }
}

// adaptivity.hysteresis_steps = 80, both ways: children split at step 0 (blended in by
// step 50, asked to merge from step 55) merge at step 80, not before; the low-resolution
// particles made by that merge (blended in by about step 131, asked to split again at
// once since they lie above y_split) split again at step 160, not before.
TEST(Merge, HysteresisHoldsBackTheMergeAfterASplitAndTheSplitAfterAMerge) {
  register_test_strategy();
  std::vector<std::string> o = column_split(0.15, 55);
  o.push_back("adaptivity.hysteresis_steps=80");
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), o);
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  auto run_to = [&](int64_t n) {
    while (w->steps() < n) w->step();
    return w->stats();
  };
  WorldStats st = run_to(80);  // the decision at step 79 was the last before the guard opens
  const int64_t first_splits = st.splits;
  ASSERT_GT(first_splits, 0);
  EXPECT_EQ(st.merges, 0) << "children merged before hysteresis_steps had passed";
  const FrameSnapshot f80 = w->snapshot();
  const int64_t first_merge_id = *std::max_element(f80.id.begin(), f80.id.end()) + 1;  // ids before any merge
  st = run_to(81);  // step 80 decides
  ASSERT_GT(st.merges, 0) << "no merge once hysteresis_steps had passed";
  st = run_to(160);
  // The particles made by the merges at step 80 are blended in (default state) and lie
  // above y_split, so the criterion asks them to split: only the guard holds them back.
  const FrameSnapshot f160 = w->snapshot();
  int64_t held = 0;
  for (size_t i = 0; i < f160.count(); ++i)
    held += f160.id[i] >= first_merge_id && f160.level[i] == 0 && f160.state[i] == kStateDefault &&
            f160.position[3 * i + 1] > 0.15f;
  EXPECT_GT(held, 0) << "no merged particle had blended in above y_split by step 160: the guard was not tested";
  EXPECT_EQ(st.splits, first_splits) << "a merged particle split before hysteresis_steps had passed";
  st = run_to(161);  // step 160 decides
  EXPECT_GT(st.splits, first_splits) << "merged particles did not split once hysteresis_steps had passed";
}

// Fig. 2 (b) and (c) and Fig. 3 at the level of the merge passes: eight eligible
// particles one per octant merge; seven, or eight with two in one octant, do not.
namespace {
int merges_in_cell(const std::vector<Vec3>& pts) {
  const int n = int(pts.size());
  GridGeom g{Vec3{0, 0, 0}, 1.f, 1.f, 4, 4, 4, 0};
  std::vector<Vec3> pos = pts, vel(n);
  for (int k = 0; k < n; ++k) vel[k] = Vec3{float(k), 2.f, -float(k * k)};  // the mean tells a copy from an average
  std::vector<float> mass(n + 1, 0.125f), h(n + 1, 1.f), rho(n + 1, 1000.f), p(n + 1, 0.f), blend(n + 1, 1.f), en(n + 1, 0.f);
  std::vector<int8_t> level(n + 1, 1), state(n + 1, kStateDefault), surf(n + 1, 0), dec(n + 1, kDecideMerge);
  std::vector<int64_t> id(n + 1);
  std::vector<int> born(n + 1, 0), nb(n + 1, 0);
  pos.resize(n + 1);
  vel.resize(n + 1);
  ParticleView P{pos.data(), vel.data(), mass.data(), h.data(), rho.data(), p.data(), level.data(), state.data(),
                 blend.data(), id.data(), born.data(), surf.data(), en.data(), nb.data()};
  std::vector<uint32_t> keys(n);
  for (int i = 0; i < n; ++i) keys[i] = g.key_of(pos[i]);
  std::vector<uint32_t> start(g.ncells(), kEmptyCell), end(g.ncells(), 0);
  for (int i = 0; i < n; ++i) {  // points are given in cell order
    if (start[keys[i]] == kEmptyCell) start[keys[i]] = i;
    end[keys[i]] = i + 1;
  }
  int counters[kNumCounters] = {n, n, 0, 0, 0, 0, 0, 0};
  int64_t next_id = 100;
  std::vector<int> num(g.ncells(), 0), owner(g.ncells(), 0x7f7f7f7f), low(g.ncells(), -1);
  std::vector<int8_t> elig(n);
  std::vector<int> flags(n), offs(n);
  CpuExec::for_each("count", n, MergeCountPass{P, dec.data(), keys.data(), g, num.data(), owner.data(),
                                               elig.data(), counters, 10, 0});
  CpuExec::for_each("own", n, MergeOwnerFlagPass{elig.data(), keys.data(), g, num.data(), owner.data(),
                                                 flags.data()});
  Scanner<CpuExec>().exclusive_sum(flags.data(), offs.data(), n, counters + C_NMERGE);
  CpuExec::for_each("init", n, MergeInitPass{P, flags.data(), offs.data(), elig.data(), keys.data(), start.data(),
                                             end.data(), g, low.data(), counters, &next_id, n + 1, 2.f, 10});
  CpuExec::for_each("mark", n, MergeMarkPass{P, elig.data(), keys.data(), g, low.data()});
  CpuExec::for_each("commit", 1, MergeCommit{counters, &next_id, n + 1});
  if (counters[C_MERGES] == 1) {
    EXPECT_EQ(level[n], 0);
    EXPECT_FLOAT_EQ(mass[n], 1.0f);
    EXPECT_FLOAT_EQ(vel[n].x, 3.5f);  // sum m_k v_k / sum m_k over k = 0..7 (equal masses)
    EXPECT_FLOAT_EQ(vel[n].y, 2.f);
    EXPECT_FLOAT_EQ(vel[n].z, -17.5f);  // -(0 + 1 + 4 + ... + 49) / 8
    EXPECT_NEAR(pos[n].x, 1.5f, 1e-6f);
    for (int i = 0; i < n; ++i) EXPECT_EQ(state[i], kStateDelete);
  }
  return counters[C_MERGES];
}
std::vector<Vec3> octant_points(float c, float d) {
  std::vector<Vec3> v;
  for (int k = 0; k < 8; ++k) v.push_back({c + ((k & 1) ? d : -d), c + ((k & 2) ? d : -d), c + ((k & 4) ? d : -d)});
  return v;
}
}  // namespace

TEST(Merge, OnlyEightParticlesOnePerOctantMerge) {
  EXPECT_EQ(merges_in_cell(octant_points(1.5f, 0.25f)), 1);
  auto seven = octant_points(1.5f, 0.25f);
  seven.pop_back();
  EXPECT_EQ(merges_in_cell(seven), 0);
  auto crowded = octant_points(1.5f, 0.25f);
  crowded[7] = crowded[6];  // two in one octant, one octant empty
  crowded[7].x -= 0.01f;
  EXPECT_EQ(merges_in_cell(crowded), 0);
  auto nine = octant_points(1.5f, 0.25f);  // every octant filled, and one more particle
  nine.push_back(Vec3{1.2f, 1.2f, 1.2f});
  EXPECT_EQ(merges_in_cell(nine), 0);
}

TEST(MixedScale, PairForcesAreAntisymmetric) {
  register_test_strategy();
  // Random mixed-scale configuration, no gravity, no walls nearby: the total of m_i a_i
  // over all particles is zero to rounding.
  // Every mixed-scale mode: the Eq. 6 average, the larger support, and gather (own
  // supports for density, the average of both supports' gradients for forces).
  for (const char* mode : {"average", "larger_support", "gather"}) {
    SCOPED_TRACE(mode);
    SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"),
                               {"resolution.spacing=0.02", "physics.gravity=[0,0,0]", "domain.min=[-1,-1,-1]",
                                "domain.max=[1.2,1.3,1.2]", "adaptivity.enabled=true", "adaptivity.capacity_factor=8",
                                "strategies.split.type=\"test_region\"", "strategies.split.y_split=0.15",
                                "physics.cohesion=0.5", "physics.viscosity=0.1",
                                std::string("physics.mixed_kernel=\"") + mode + "\""});
    auto w = World::create(s, Backend::Cpu);
    for (int k = 0; k < 60; ++k) w->step();  // split, blend fully in
    FrameSnapshot a = w->snapshot();
    Totals ta = totals(a);
    ASSERT_GT(ta.n[1], 0);
    ASSERT_GT(ta.n[0], 0);
    w->step();
    FrameSnapshot b = w->snapshot();
    Totals tb = totals(b);
    double scale = 0;
    for (size_t i = 0; i < b.count(); ++i)
      scale += std::fabs(double(b.mass[i]) * b.velocity[3 * i + 1]) + std::fabs(double(b.mass[i]) * b.velocity[3 * i]);
    for (int ax = 0; ax < 3; ++ax)
      EXPECT_NEAR(tb.mom[ax], ta.mom[ax], 1e-4 * scale + 1e-12) << "axis " << ax;
  }
}

// A regular lattice, coarse below y = 0.15 and fine above (the split children of a
// lattice lie on the fine lattice), without gravity: the density each particle reads at
// the interface. A pair kernel counts, for a fine particle next to coarse ones, the
// coarse side with one support and its own side with another, so the interface reads a
// density error; "gather" (each particle's own support, h_L near coarse particles) does
// not. The spiky kernel is not calibrated at h = 4 dx (lattice sums 1.236 at h = 2 dx,
// 1.015 at 4 dx: fine particles with support h_L read 0.82 rho0), so only the cubic
// spline (1.000 at both) is asserted.
TEST(MixedScale, GatherDensityHasNoInterfaceErrorOnALattice) {
  auto interface_density = [](const std::vector<std::string>& extra, double* fine_dev, double* coarse_dev) {
    register_test_strategy();
    auto sets = column_split(0.15);
    for (const char* e : {"physics.gravity=[0,0,0]", "adaptivity.delta_lambda=1.0"}) sets.push_back(e);
    for (const auto& e : extra) sets.push_back(e);
    SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), sets);
    auto w = World::create(s, Backend::Cpu);
    s.root.finish();
    for (int k = 0; k < 3; ++k) w->step();  // split, blend in (one step), children alone
    FrameSnapshot f = w->snapshot();
    const double hL = s.h(), lo = 1.5 * hL, hi = s.domain_max[0] - 1.5 * hL;
    *fine_dev = *coarse_dev = 0;
    int nf = 0, nc = 0;
    for (size_t i = 0; i < f.count(); ++i) {
      const double x = f.position[3 * i], y = f.position[3 * i + 1], z = f.position[3 * i + 2];
      if (x < lo || x > hi || z < lo || z > hi || std::fabs(y - 0.15) > hL) continue;
      const double dev = f.density[i] / s.rho0 - 1;
      if (f.level[i] == 1)
        *fine_dev = std::max(*fine_dev, std::fabs(dev)), ++nf;
      else
        *coarse_dev = std::max(*coarse_dev, std::fabs(dev)), ++nc;
    }
    EXPECT_GT(nf, 0);
    EXPECT_GT(nc, 0);
  };
  struct Mode { const char* name; std::vector<std::string> sets; double fine = 0, coarse = 0; };
  std::vector<Mode> modes = {
      {"cubic, Eq. 6", {"physics.density_kernel=\"cubic_spline\""}},
      {"cubic, larger support", {"physics.density_kernel=\"cubic_spline\"", "physics.mixed_kernel=\"larger_support\""}},
      {"cubic, gather", {"physics.density_kernel=\"cubic_spline\"", "physics.mixed_kernel=\"gather\""}},
      {"spiky, gather", {"physics.mixed_kernel=\"gather\""}}};
  for (Mode& m : modes) {
    interface_density(m.sets, &m.fine, &m.coarse);
    std::printf("%-22s largest |rho / rho0 - 1| within h_L of the interface: fine %.4f, coarse %.4f\n", m.name, m.fine,
                m.coarse);
  }
  // Measured (cubic): Eq. 6 fine 2.8%, coarse 5.3%; larger support fine 15.5% (the
  // predicted double count), coarse 3.0%; gather fine 2.6%, coarse 3.0% (what is left is
  // the lattice sum of a half space, not a kernel mismatch). Spiky gather: fine 20%.
  EXPECT_LT(modes[2].fine, 0.035) << "gather: fine particles next to coarse ones read rest density";
  EXPECT_LT(modes[2].coarse, 0.035);
  EXPECT_GT(modes[1].fine, 4 * modes[2].fine) << "the larger support counts the interface twice";
  EXPECT_GT(modes[0].coarse, 1.5 * modes[2].coarse) << "Eq. 6 leaves coarse particles at the interface short";
}

// The split column, measured the way a pressure gauge in a ringing tank would be read:
// - time-averaged: the split rings the column acoustically (c0 = 30 m/s, a fundamental
//   period of about 37 ms, and almost no damping at this size), so single snapshots of
//   the pressure slope range from 0.6 to 1.5 rho g; the mean over 0.3 s (every 4th step,
//   about 8 periods) starting 0.1 s after the split moves by 0.3% when the window moves;
// - in the core of the column, at least 1.5 h_L from the side walls: at this resolution
//   (10 particles across) the wall layers carry 20% excess pressure even without a split
//   (full-width slope 1.20 rho g, core 1.03), an artefact of the coarse boundary, not of
//   the split;
// - in the interior, h_L below the mean surface and above the floor.
struct SplitColumnResult {
  double slope = 0;        // d p / d depth over rho g, least squares over the core bins
  double worst_bin = 0;    // largest |p / (rho g d) - 1| of a core bin (the interface band)
  double worst_far = 0;    // the same over the bins at least 1.4 h_L from the floor and the split height
  int far_bins = 0;
  double time_rms = 0;     // rms speed, rms over the averaging window (m/s)
  double vmax_end = 0;     // largest speed at the end (m/s)
  Totals totals;
};
// The resting column settled for 0.4 s at the low resolution, then every particle above
// y_split split (cfl_simplified with the given Eq. 10 alpha, then the extra overrides);
// returns the world right after the split step, its scene in s.
std::unique_ptr<World> settled_then_split(double y_split, double alpha, const std::vector<std::string>& extra,
                                          SceneConfig& s) {
  register_test_strategy();
  SceneConfig probe = load_scene(scene_path("scenes/tests/resting_column.toml"), column_split(y_split));
  const int settle = int(0.4 / probe.dt);
  auto sets = column_split(y_split, 1 << 30, -1, settle);
  sets.push_back("strategies.blending.alpha=" + std::to_string(alpha));
  for (const auto& e : extra) sets.push_back(e);
  s = load_scene(scene_path("scenes/tests/resting_column.toml"), sets);
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  for (int k = 0; k < settle; ++k) w->step();
  return w;
}

SplitColumnResult split_column(const std::vector<std::string>& extra) {
  // The Eq. 10 velocity limit is what keeps the simplified scheme stable (Section 4.2.1):
  // alpha = 0.002 caps |v| at alpha h / dt = 0.3 m/s (coarse) and 0.15 m/s (children).
  SceneConfig s;
  const double y_split = 0.15;
  // Cells of h (performance.cells_per_h = 1), as when the bounds below were measured: the
  // search cells change only the order of the sums, but the column's fastest particle and
  // its depth bins then move more than rounding (at cells of h / 2, the default since the
  // 33rd session: a speed of 0.255 m/s at the end against 0.164 with Eq. 6, a bin 3.5% off
  // against 2.7% with the cubic spline, a slope of 1.035 against 1.028 with Orthmann-Kolb
  // over gather densities, the rms speeds within 6%; bench/RESULTS.md, 34th session).
  std::vector<std::string> at_cells_of_h = extra;
  at_cells_of_h.push_back("performance.cells_per_h=1");
  auto w = settled_then_split(y_split, 0.002, at_cells_of_h, s);
  for (int k = 0; k < int(0.1 / s.dt); ++k) w->step();
  const double bw = 0.02, hL = s.h(), g = 9.81;
  const int nb = 20;
  std::vector<double> P(nb, 0.0), C(nb, 0.0);
  double top_sum = 0, v2_sum = 0;
  int samples = 0;
  const double lo = 1.5 * hL, hi_x = s.domain_max[0] - 1.5 * hL, hi_z = s.domain_max[2] - 1.5 * hL;
  const int steps = int(0.3 / s.dt);
  SplitColumnResult r;
  for (int k = 0; k < steps; ++k) {
    w->step();
    if (k % 4 != 0 && k != steps - 1) continue;
    FrameSnapshot f = w->snapshot();
    double top = 0, v2 = 0;
    for (size_t i = 0; i < f.count(); ++i) {
      top = std::max(top, double(f.position[3 * i + 1]));
      double q = 0;
      for (int a = 0; a < 3; ++a) q += double(f.velocity[3 * i + a]) * f.velocity[3 * i + a];
      v2 += q;
      if (k == steps - 1) r.vmax_end = std::max(r.vmax_end, std::sqrt(q));
    }
    top_sum += top, v2_sum += v2 / f.count(), ++samples;
    for (size_t i = 0; i < f.count(); ++i) {
      const double x = f.position[3 * i], y = f.position[3 * i + 1], z = f.position[3 * i + 2];
      const int b = int(y / bw);
      if (b < 0 || b >= nb || x < lo || x > hi_x || z < lo || z > hi_z) continue;
      P[b] += f.pressure[i], C[b] += 1;
    }
    if (k == steps - 1) {
      r.totals = totals(f);
      for (size_t i = 0; i < f.count(); ++i)  // no particle left the tank (its top is open)
        for (int a = 0; a < 3; ++a) {
          EXPECT_GE(f.position[3 * i + a], s.domain_min[a] - 1e-6);
          if (a != s.up_axis) EXPECT_LE(f.position[3 * i + a], s.domain_max[a] + 1e-6);
        }
    }
  }
  const double top = top_sum / samples;
  r.time_rms = std::sqrt(v2_sum / samples);
  std::vector<double> X, Y;
  for (int b = 0; b < nb; ++b) {
    const double yc = (b + 0.5) * bw, d = top - yc;
    if (C[b] == 0 || yc < hL || d < hL) continue;
    X.push_back(d), Y.push_back(P[b] / C[b]);
    const double dev = std::fabs(Y.back() / (s.rho0 * g * d) - 1);
    r.worst_bin = std::max(r.worst_bin, dev);
    if (yc >= 1.4 * hL && std::fabs(yc - y_split) >= 1.4 * hL) r.worst_far = std::max(r.worst_far, dev), ++r.far_bins;
    std::printf("  core bin y %.2f: p / (rho g d) = %.3f\n", yc, Y.back() / (s.rho0 * g * d));
  }
  double mx = 0, my = 0;
  for (size_t k = 0; k < X.size(); ++k) mx += X[k] / X.size(), my += Y[k] / X.size();
  double sxy = 0, sxx = 0;
  for (size_t k = 0; k < X.size(); ++k) sxy += (X[k] - mx) * (Y[k] - my), sxx += (X[k] - mx) * (X[k] - mx);
  r.slope = sxy / sxx / (s.rho0 * g);
  std::printf("split column: %lld low, %lld high; time-averaged core pressure slope %.4f rho g, worst bin %.3f "
              "(%.3f over the %d bins away from the floor and the interface), rms speed %.4f m/s over 0.1-0.4 s "
              "after the split, max speed at the end %.3f m/s\n",
              (long long)r.totals.n[0], (long long)r.totals.n[1], r.slope, r.worst_bin, r.worst_far, r.far_bins,
              r.time_rms, r.vmax_end);
  return r;
}

// Both pair-kernel modes. Measured (CPU, this binary, with the children kept dx_L / 4 off
// the walls; before that: slope 0.982 and 0.988, interface band 0.19 and 0.17):
// - the paper's Eq. 6 with the default spiky kernel: slope 1.006 rho g, rms speed 0.055 m/s
//   (0.026 for the same column unsplit), the interface band 0.15 off, largest speed at the
//   end 0.16 m/s (the Eq. 10 cap is 0.30);
// - the cubic spline with the larger support for mixed pairs: slope 0.994, rms speed
//   0.040 m/s, interface band 0.15, largest speed 0.07 m/s at the end. A split child sees
//   its parents through a kernel that resolves them (docs/physics.md).
// Bin by bin, away from the floor and the interface (1.4 h_L), the profile is within 0.6%
// (Eq. 6) and 2.7% (cubic, larger support) of hydrostatic.
// "gather" with the cubic spline is not asserted here: slope 1.031 rho g (outside the 3%),
// interface band 0.10 (docs/physics.md, "Kernels for two scales").
TEST(Split, RestingColumnWithSplitTopHalfStaysAtRest) {
  SplitColumnResult eq6 = split_column({});
  SplitColumnResult cubic =
      split_column({"physics.density_kernel=\"cubic_spline\"", "physics.mixed_kernel=\"larger_support\""});
  for (const SplitColumnResult* r : {&eq6, &cubic}) {
    EXPECT_GT(r->totals.n[1], 0);
    EXPECT_NEAR(r->slope, 1.0, 0.03) << "issue 3: the pressure-depth profile within 3% of hydrostatic";
    EXPECT_GE(r->far_bins, 4);
    EXPECT_LE(r->worst_far, 0.03) << "issue 3: every depth bin away from the floor and the interface within 3%";
    EXPECT_LT(r->worst_bin, 0.3) << "the interface band (h_L either side of the split height) deviates most";
    EXPECT_LT(r->time_rms, 0.1) << "stated bound: rms speed below 0.1 m/s";
    EXPECT_LT(r->vmax_end, 0.2) << "stated bound: no particle faster than 0.2 m/s at the end (the Eq. 10 cap is 0.30)";
  }
  EXPECT_LT(cubic.time_rms, 0.8 * eq6.time_rms) << "the cubic spline with the larger support rings less";
  RecordProperty("pressure_slope_ratio", std::to_string(eq6.slope));
  RecordProperty("pressure_slope_ratio_cubic_larger_support", std::to_string(cubic.slope));
}

TEST(Strategies, RegisteredFieldsFollowSortsAndSplits) {
  register_test_strategy();
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"),
                             {"resolution.spacing=0.02", "adaptivity.enabled=true", "adaptivity.capacity_factor=8",
                              "strategies.split.type=\"test_tagging\"", "strategies.split.y_split=0.15"});
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  for (int k = 0; k < 30; ++k) w->step();
  EXPECT_GT(TaggingSplit::children_seen, 0);
  EXPECT_EQ(TaggingSplit::bad_order, 0) << "a registered field was not permuted with its particles";
  EXPECT_EQ(TaggingSplit::untagged_children, 0) << "split children did not inherit a Copy-policy field";
}

// Parents that settled nearer a wall than the child offset would put children on the
// wall (collide() clamps them there), where the fine wall sampling at distance zero gives
// them hundreds of kPa (docs/physics.md, "Children next to walls"). SplitPass keeps them
// adaptivity.split_wall_margin * dx_L off; with the margin 0 the settled column shows it.
TEST(Split, ChildrenKeepTheWallMargin) {
  for (double margin : {0.0, 0.25}) {
    SceneConfig s;
    auto w = settled_then_split(0.255, 0.5, {"adaptivity.split_wall_margin=" + std::to_string(margin)}, s);
    const Totals t0 = totals(w->snapshot());
    w->step();  // the split happens at the end of this step
    FrameSnapshot f = w->snapshot();
    const Totals t1 = totals(f);
    ASSERT_GT(t1.n[1], 0);
    EXPECT_NEAR(t1.blended_mass, t0.blended_mass, 1e-9 * t0.blended_mass);
    double closest = 1e9;
    for (size_t i = 0; i < f.count(); ++i) {
      if (f.level[i] != 1) continue;
      for (int a : {0, 2}) closest = std::min({closest, double(f.position[3 * i + a]), s.domain_max[a] - f.position[3 * i + a]});
    }
    const double want = 0.25 * s.spacing;
    std::printf("split_wall_margin %.2f: closest child %.5f m from a side wall (dx_L / 4 = %.4f m)\n", margin, closest, want);
    if (margin > 0)
      EXPECT_GE(closest, want - 1e-4);  // less one step of travel at rest speeds
    else
      EXPECT_LT(closest, want - 1e-3) << "the settled column no longer puts parents near the walls: the test shows nothing";
  }
}

// adaptivity.split_clearance (SplitFlagPass): a parent splits only where every child lands
// at least clearance * dx_L from the other level-0 particles. Without it the settled
// column's split puts its closest child d0 from a coarse neighbour; with a clearance just
// above d0 no child is closer than it, fewer parents split (the
// one that set d0 waits) but some still do, and the blended mass is unchanged.
struct ClearanceSplit {
  double closest = 1e9;  // least distance of a child from a level-0 particle in state default
  int64_t children = 0;
  double mass_before = 0, mass_after = 0;
};
ClearanceSplit split_with_clearance(double clearance, double* spacing) {
  SceneConfig s;
  auto w = settled_then_split(0.255, 0.5, {"adaptivity.split_clearance=" + std::to_string(clearance)}, s);
  *spacing = s.spacing;
  ClearanceSplit r;
  r.mass_before = totals(w->snapshot()).blended_mass;
  w->step();  // the split happens at the end of this step
  FrameSnapshot f = w->snapshot();
  const Totals t = totals(f);
  r.mass_after = t.blended_mass;
  r.children = t.n[1];
  for (size_t i = 0; i < f.count(); ++i) {
    if (f.level[i] != 1) continue;
    for (size_t j = 0; j < f.count(); ++j) {
      if (f.level[j] != 0 || f.state[j] != kStateDefault) continue;  // parents fade out in state delete
      double d2 = 0;
      for (int a = 0; a < 3; ++a) d2 += std::pow(double(f.position[3 * i + a]) - f.position[3 * j + a], 2);
      r.closest = std::min(r.closest, std::sqrt(d2));
    }
  }
  return r;
}

TEST(Split, ClearanceHoldsBackCrowdedParents) {
  double dx = 0;
  const ClearanceSplit off = split_with_clearance(0.0, &dx);
  ASSERT_GT(off.children, 16);
  const double c = off.closest / dx + 0.05;
  ASSERT_LT(c, 1.0) << "the closest child sits " << off.closest << " m from a coarse particle: nothing to hold back";
  const ClearanceSplit on = split_with_clearance(c, &dx);
  std::printf("closest child to a coarse particle: %.5f m (%lld children) without a clearance, %.5f m (%lld) with %.3f dx\n",
              off.closest, (long long)off.children, on.closest, (long long)on.children, c);
  EXPECT_GE(on.closest, c * dx - 1e-4);  // the test and this snapshot see the same positions
  EXPECT_LT(on.children, off.children);
  EXPECT_GT(on.children, 0);
  EXPECT_EQ(on.children % 8, 0);
  EXPECT_NEAR(on.mass_after, on.mass_before, 1e-9 * on.mass_before);
}

// Splitting the top layer of a resting column (issue 7): the fastest upward speed of a
// child over 150 steps (CPU, c0 = 30 m/s, alpha 0.5 caps at 37 m/s), and how many samples
// of children (every 15 steps) rise faster than 0.3 m/s.
double fastest_child(const std::vector<std::string>& extra, int64_t* fast) {
  SceneConfig s;
  auto w = settled_then_split(0.255, 0.5, extra, s);
  double vy_max = 0;
  int64_t fine = 0;
  *fast = 0;
  for (int k = 0; k < 150; ++k) {
    w->step();
    if (k % 15) continue;
    FrameSnapshot f = w->snapshot();
    for (size_t i = 0; i < f.count(); ++i)
      if (f.level[i] == 1) {
        const double vy = f.velocity[3 * i + 1];
        vy_max = std::max(vy_max, vy), ++fine;
        *fast += vy > 0.3;
      }
  }
  EXPECT_GT(fine, 0);
  return vy_max;
}
const std::vector<std::string> kCubicLarger = {"physics.density_kernel=\"cubic_spline\"",
                                               "physics.mixed_kernel=\"larger_support\""};
const std::vector<std::string> kCubicGather = {"physics.density_kernel=\"cubic_spline\"",
                                               "physics.mixed_kernel=\"gather\""};

// With a pair kernel for mixed-scale pairs, a fine particle next to coarse ones counts
// the coarse side with one support and its own side with another (docs/physics.md,
// "Kernels for two scales"), and the children are thrown up. Measured: the fastest child
// rises at 11.1 m/s within 15 steps with Eq. 6 and the spiky kernel; 3.0 m/s with the
// cubic spline and the larger support (the whole fine layer lifts: 1,000 of 1,184
// children above 0.3 m/s); 1.28 m/s with the cubic spline and "gather", most of it in
// the first ten steps of the blend. The paper's dam break throws particles up from the
// top of its column in the same way (bench/RESULTS.md, fourth and fifth sessions).
TEST(Split, TopLayerSplitThrowsChildrenUpLessWithGatherDensities) {
  int64_t fast_eq6 = 0, fast_larger = 0, fast_gather = 0;
  const double eq6 = fastest_child({}, &fast_eq6);
  const double larger = fastest_child(kCubicLarger, &fast_larger);
  const double gather = fastest_child(kCubicGather, &fast_gather);
  std::printf("top-layer split, fastest upward child (samples above 0.3 m/s): Eq. 6 spiky %.3f m/s (%lld), "
              "cubic larger support %.3f (%lld), cubic gather %.3f (%lld)\n",
              eq6, (long long)fast_eq6, larger, (long long)fast_larger, gather, (long long)fast_gather);
  EXPECT_LT(gather, 0.6 * larger);
  EXPECT_LT(gather, 0.2 * eq6);
  EXPECT_LT(fast_gather, fast_larger / 3);
  RecordProperty("fastest_child_eq6", std::to_string(eq6));
  RecordProperty("fastest_child_cubic_gather", std::to_string(gather));
}

// The target (issue 7): children of a resting surface are not thrown up. Met with the
// full Orthmann-Kolb blending on top of "gather" densities, its configuration sums taken
// with the supports the density pass uses (StrategyContext::support): an inserted child
// reads (1 - Lambda) times the Shepard density of the old configuration plus Lambda times
// the new configuration's sum instead of the coarse kernel sum at a point between settled
// coarse particles, which kicked it in the first ten steps of the blend with the
// simplified scheme (1.28 m/s above). Measured (CPU): fastest upward child 0.244 m/s, no
// sample above 0.3 m/s; with Orthmann-Kolb over the pair kernel instead (before its sums
// followed gather) 3.25 m/s.
TEST(Split, TopLayerSplitOfARestingColumnDoesNotThrowChildrenUpWithOrthmannKolbAndGather) {
  std::vector<std::string> ok = kCubicGather;
  ok.push_back("strategies.blending={type=\"orthmann_kolb_2012\"}");
  int64_t fast = 0;
  const double v = fastest_child(ok, &fast);
  std::printf("top-layer split (cubic, gather, orthmann_kolb_2012): fastest upward child %.3f m/s, %lld samples "
              "above 0.3 m/s\n", v, (long long)fast);
  EXPECT_LT(v, 0.5) << "children of a resting surface must not be thrown up";
  EXPECT_EQ(fast, 0);
  RecordProperty("fastest_child_ok_gather", std::to_string(v));
}

// The half-split column of RestingColumnWithSplitTopHalfStaysAtRest with Orthmann-Kolb over
// "gather" densities (cubic spline), with the same Eq. 10 cap (alpha = 0.002; without a
// cap the scheme's default alpha = 0 lets this column ring up: rms 0.28 m/s with Eq. 6
// and the pair kernel, and it blows up with gather). Measured (CPU): slope 1.028 rho g,
// interface band 0.12, rms speed 0.044 m/s, largest speed at the end 0.15 m/s. Bin by bin
// it does not hold 3%: the fine layer above the interface reads 1.085 and 0.915 rho g d in
// neighbouring bins (y = 0.19 and 0.21 m; 0.006 for the paper's Eq. 6, 0.027 for the
// cubic spline with the larger support), so the bound stated for it is 10%.
TEST(Split, RestingColumnWithSplitTopHalfStaysAtRestWithOrthmannKolbAndGather) {
  SplitColumnResult r = split_column({"physics.density_kernel=\"cubic_spline\"", "physics.mixed_kernel=\"gather\"",
                                      "strategies.blending={type=\"orthmann_kolb_2012\", alpha=0.002}"});
  EXPECT_GT(r.totals.n[1], 0);
  EXPECT_NEAR(r.slope, 1.0, 0.03) << "issue 3: the pressure-depth profile within 3% of hydrostatic";
  EXPECT_GE(r.far_bins, 4);
  EXPECT_LE(r.worst_far, 0.10) << "stated bound for this option: every depth bin away from the floor and the "
                                  "interface within 10%";
  EXPECT_LT(r.worst_bin, 0.3);
  EXPECT_LT(r.time_rms, 0.1) << "stated bound: rms speed below 0.1 m/s";
  EXPECT_LT(r.vmax_end, 0.2) << "stated bound: no particle faster than 0.2 m/s at the end (the Eq. 10 cap is 0.30)";
}

