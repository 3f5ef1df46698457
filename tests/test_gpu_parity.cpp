// CPU and CUDA backends agree: the same scene stepped N times gives the same particles
// (matched by id) within a stated tolerance. Labelled "gpu"; skipped without a GPU.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
#include "tests/neighbor_list_exact.h"
#include "tests/multi_rate_exact.h"
#include "tests/staged_exact.h"

using namespace sph;

// Also with the tuning knobs that reorder the neighbour sums (teams of lanes, finer
// search cells): the CPU backend emulates the GPU's team reduction (CpuExec).
TEST(GpuParity, DamBreakSmallSameStateAfterSteps) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  const std::vector<std::vector<std::string>> tunings = {
      {},
      {"performance.lanes_per_particle=4", "performance.cells_per_h=2"},
      {"performance.lanes_per_particle=4", "performance.cells_per_h=2", "performance.lane_split=\"rows\""},
      {"performance.lanes_per_particle=1", "performance.staged_search=true"}};
  for (const auto& tuning : tunings) {
    std::string name = tuning.empty() ? "defaults" : tuning[0];
    for (size_t k = 1; k < tuning.size(); ++k) name += ", " + tuning[k];
    SCOPED_TRACE(name);
    SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml", tuning);
    auto cpu = World::create(s, Backend::Cpu);
    auto gpu = World::create(s, Backend::Cuda);
    const int steps = 200;
    for (int k = 0; k < steps; ++k) {
      cpu->step();
      gpu->step();
    }
    FrameSnapshot a = cpu->snapshot(), b = gpu->snapshot();
    ASSERT_EQ(a.count(), b.count());
    std::unordered_map<int64_t, size_t> idx;
    for (size_t i = 0; i < b.count(); ++i) idx[b.id[i]] = i;
    double max_dx = 0, max_drho = 0, sum_dx = 0;
    for (size_t i = 0; i < a.count(); ++i) {
      size_t j = idx.at(a.id[i]);
      double d2 = 0;
      for (int c = 0; c < 3; ++c) {
        double d = double(a.position[3 * i + c]) - b.position[3 * j + c];
        d2 += d * d;
      }
      max_dx = std::max(max_dx, std::sqrt(d2));
      sum_dx += std::sqrt(d2);
      max_drho = std::max(max_drho, std::fabs(double(a.density[i]) - b.density[j]) / s.rho0);
    }
    std::printf("parity after %d steps: max |dx| = %.3g m (%.3g spacings), mean %.3g m, max |drho|/rho0 = %.3g\n",
                steps, max_dx, max_dx / s.spacing, sum_dx / a.count(), max_drho);
    // Stated tolerance: float rounding differs (FMA contraction, and the CUDA code's
    // approximate square roots and divisions, SPINDRIFT_CUDA_FAST_MATH; the summation
    // order inside a cell is the same), and a dam break amplifies it; after 200 steps
    // every particle is within 5% of a spacing and densities within 0.5% (H100 with fast
    // math, 36th session: at most 0.0024 spacings and 0.14%).
    EXPECT_LT(max_dx, 0.05 * s.spacing);
    EXPECT_LT(max_drho, 0.005);
  }
}

namespace {
// The paper's split_merge scene reduced to about `count` starting particles, with extra
// overrides, stepped `steps` times on both backends; the statistics of each. Decisions
// every 10 steps (the scene's 25 since the 24th session), as when these tolerances were
// set: more decisions in the short run, so that enough splits are compared.
struct BothBackends {
  WorldStats cpu, gpu;
};
BothBackends split_merge_on_both(std::vector<std::string> sets, int count = 4000, int steps = 400) {
  register_builtin_strategies(StrategyRegistry::global());
  sets.insert(sets.begin(), {"resolution.target_count=" + std::to_string(count), "adaptivity.decide_interval=10"});
  SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/paper/split_merge.toml", sets);
  auto cpu = World::create(s, Backend::Cpu);
  auto gpu = World::create(s, Backend::Cuda);
  s.root.finish();  // every override was read
  for (int k = 0; k < steps; ++k) {
    cpu->step();
    gpu->step();
  }
  return {cpu->stats(), gpu->stats()};
}
// The stated tolerance of every count comparison: 5% of the CPU's count per level (+8
// high, +1 low), since split decisions near the threshold may flip on rounding
// differences; something must have split, or nothing was compared.
void expect_counts_agree(const BothBackends& r, const std::string& what) {
  const WorldStats &a = r.cpu, &b = r.gpu;
  std::printf("%s: cpu %lld low / %lld high (%lld splits, %lld merges), gpu %lld low / %lld high (%lld splits, "
              "%lld merges)\n",
              what.c_str(), (long long)a.per_level[0], (long long)a.per_level[1], (long long)a.splits,
              (long long)a.merges, (long long)b.per_level[0], (long long)b.per_level[1], (long long)b.splits,
              (long long)b.merges);
  EXPECT_GT(a.per_level[1], 0) << what << ": nothing split, so nothing was compared";
  EXPECT_NEAR(double(a.per_level[1]), double(b.per_level[1]), 0.05 * a.per_level[1] + 8) << what;
  EXPECT_NEAR(double(a.per_level[0]), double(b.per_level[0]), 0.05 * a.per_level[0] + 1) << what;
  EXPECT_TRUE(std::isfinite(b.max_speed)) << what;
}
}  // namespace

// The paper's split-and-merge scenario, reduced to about 4,000 starting particles: the
// CPU and CUDA runs agree on particle counts per level (expect_counts_agree).
TEST(GpuParity, SplitMergeCountsPerLevelAgree) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  expect_counts_agree(split_merge_on_both({}), "split_merge after 400 steps");
}

// The same with the cubic spline density kernel and each alternative for mixed-scale
// pairs (physics.density_kernel, physics.mixed_kernel: the larger support, and gather
// with its GatherSupportPass): the kernel choice reaches the CUDA passes as it reaches
// the CPU ones (same tolerances, plus the mean density error).
void expect_cubic_mode_agrees(const char* mode) {
  const BothBackends r = split_merge_on_both(
      {"physics.density_kernel=\"cubic_spline\"", std::string("physics.mixed_kernel=\"") + mode + "\""});
  expect_counts_agree(r, std::string("split_merge, cubic spline + ") + mode + ", after 400 steps");
  const WorldStats &a = r.cpu, &b = r.gpu;
  std::printf("mean density error cpu %.4f gpu %.4f\n", a.mean_density_error, b.mean_density_error);
  EXPECT_NEAR(a.mean_density_error, b.mean_density_error, 0.1 * a.mean_density_error + 1e-4);
}
TEST(GpuParity, SplitMergeWithCubicSplineAndLargerSupportAgrees) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  expect_cubic_mode_agrees("larger_support");
}
TEST(GpuParity, SplitMergeWithCubicSplineAndGatherAgrees) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  expect_cubic_mode_agrees("gather");
}

// Contract on the CUDA backend: every registered split criterion and surface detector
// builds for CUDA from the same scene keys, runs inside a world, and gives the same
// particle counts per level as on the CPU (within the tolerance of the test above).
TEST(GpuParity, EveryStrategyIdRunsOnCudaLikeOnCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  auto& reg = StrategyRegistry::global();
  int pairs = 0;
  for (const std::string& split : reg.ids(StrategyKind::Split)) {
    if (!reg.has(StrategyKind::Split, split, Backend::Cuda)) continue;  // CPU-only test strategies
    for (const std::string& surface : reg.ids(StrategyKind::Surface)) {
      if (!reg.has(StrategyKind::Surface, surface, Backend::Cuda)) continue;
      // The scene's 5 J/kg splits nothing in 300 steps of this small scene (CPU: 0 high-
      // resolution particles with turbulence_energy and combined), so the energy criteria
      // get 0.2 J/kg (CPU: 7,008 and 3,448 at step 300).
      std::vector<std::string> sets = {"strategies.split.type=\"" + split + "\"",
                                       "strategies.split.threshold=0.2",
                                       "strategies.surface.type=\"" + surface + "\""};
      // Only the energy criteria read a threshold: drop it for the others by overriding
      // the whole table.
      if (split == "surface_only") sets = {"strategies.split={type=\"surface_only\"}",
                                           "strategies.surface.type=\"" + surface + "\""};
      expect_counts_agree(split_merge_on_both(sets, 3000, 300), split + " + " + surface + ", after 300 steps");
      ++pairs;
    }
  }
  EXPECT_GE(pairs, 3) << "the built-in split criteria (turbulence_energy, surface_only, combined) did not all run";
}

// Contract on the CUDA backend for the blending schemes: every registered id builds for
// CUDA, runs the split_merge scene and gives the counts per level of the CPU run.
TEST(GpuParity, EveryBlendingIdRunsOnCudaLikeOnCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  auto& reg = StrategyRegistry::global();
  int ids = 0;
  for (const std::string& id : reg.ids(StrategyKind::Blending)) {
    if (!reg.has(StrategyKind::Blending, id, Backend::Cuda)) continue;
    // 0.2 J/kg, as above, so that something splits (CPU at step 300: 3,448 high-resolution
    // particles with cfl_simplified, 2,888 with orthmann_kolb_2012).
    expect_counts_agree(split_merge_on_both({"strategies.split.threshold=0.2", "strategies.blending={type=\"" + id + "\"}"},
                                            3000, 300),
                        "blending " + id + ", after 300 steps");
    ++ids;
  }
  EXPECT_GE(ids, 2) << "cfl_simplified and orthmann_kolb_2012 did not both run";
}

namespace {
// Over the ids both snapshots hold: how many, and the median and largest difference of a
// particle's position (its largest axis).
struct SharedDifference {
  size_t shared = 0;
  double median = INFINITY, max = INFINITY;
};
SharedDifference shared_id_difference(const FrameSnapshot& a, const FrameSnapshot& b) {
  std::unordered_map<int64_t, size_t> idx;
  for (size_t i = 0; i < b.count(); ++i) idx[b.id[i]] = i;
  std::vector<double> d;
  for (size_t i = 0; i < a.count(); ++i) {
    auto it = idx.find(a.id[i]);
    if (it == idx.end()) continue;
    double m = 0;
    for (int c = 0; c < 3; ++c) m = std::max(m, std::fabs(double(a.position[3 * i + c]) - b.position[3 * it->second + c]));
    d.push_back(m);
  }
  SharedDifference r;
  r.shared = d.size();
  if (d.empty()) return r;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  r.median = d[d.size() / 2];
  r.max = *std::max_element(d.begin(), d.end());
  return r;
}
// Largest position difference between two snapshots, particles matched by id (0 when
// both hold the same particles at the same places bit for bit).
// Infinite when they do not hold the same particles.
double max_position_difference(const FrameSnapshot& a, const FrameSnapshot& b) {
  if (a.count() != b.count()) return INFINITY;
  const SharedDifference sd = shared_id_difference(a, b);
  if (sd.shared != a.count()) return INFINITY;
  return a.count() ? sd.max : 0.0;
}

// Two adaptive runs that should differ by rounding only: the same ids within a thousandth
// of a spacing. When a split or merge decision flipped on rounding (other ids, or another
// count), the counts stay within 1% + 8, at least 95% of the particles are in both runs,
// and the median difference of those stays within a hundredth of a spacing (a broken
// path moves most particles by far more).
void expect_close_allowing_flips(const std::string& what, const FrameSnapshot& a, const FrameSnapshot& b,
                                 double spacing) {
  const double diff = max_position_difference(a, b);
  if (std::isfinite(diff)) {
    std::printf("%s: max |dx| %.3g m (spacing %.3g m)\n", what.c_str(), diff, spacing);
    EXPECT_LT(diff, 1e-3 * spacing) << what;
    return;
  }
  const SharedDifference sd = shared_id_difference(a, b);
  std::printf("%s: a decision flipped: %zu vs %zu particles, %zu shared, median |dx| %.3g m, max %.3g m "
              "(spacing %.3g m)\n",
              what.c_str(), a.count(), b.count(), sd.shared, sd.median, sd.max, spacing);
  EXPECT_NEAR(double(b.count()), double(a.count()), 0.01 * double(a.count()) + 8) << what;
  EXPECT_GE(double(sd.shared), 0.95 * double(std::min(a.count(), b.count()))) << what;
  EXPECT_LT(sd.median, 1e-2 * spacing) << what;
}
}  // namespace

// performance.cuda_graphs: steps replayed from recorded CUDA graphs compute what steps
// launched one kernel at a time compute. Two runs without graphs give the control (the
// GPU's own run-to-run difference, 0 unless some sum depends on atomics' order); with
// graphs the difference must not exceed it. On the single-scale dam break and on the
// reduced split_merge scene with both blending schemes (splits and merges change the
// launch bound and the reorder's buffers; every graph key must follow).
TEST(GpuParity, CudaGraphStepsMatchDirectLaunches) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  {  // the defaults ("auto") are graphs and the counting sort on this backend
    auto w = World::create(load_scene(std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml"),
                           Backend::Cuda);
    EXPECT_EQ(w->scene().cuda_graphs, 1);
    EXPECT_EQ(w->scene().counting_sort, 1);
    for (int k = 0; k < 8; ++k) w->step();
    EXPECT_GT(w->graph_counts().replayed, 0);
  }
  struct Case {
    const char* scene;
    std::vector<std::string> sets;
  };
  const std::vector<Case> cases = {
      {"/scenes/tests/dam_break_small.toml", {}},
      {"/scenes/paper/split_merge.toml", {"resolution.target_count=4000", "adaptivity.decide_interval=10"}},
      {"/scenes/paper/split_merge.toml",
       {"resolution.target_count=4000", "adaptivity.decide_interval=10",
        "strategies.blending={type=\"orthmann_kolb_2012\"}"}},
      // the two kinds of step of a multi-rate pair, and second steps with and without a sort
      {"/scenes/paper/split_merge.toml",
       {"resolution.target_count=4000", "adaptivity.decide_interval=10", "adaptivity.multi_rate=true"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(std::string(c.scene) + (c.sets.size() > 1 ? " " + c.sets.back() : std::string()));
    auto run = [&](bool graphs, World::GraphCounts* gc) {
      std::vector<std::string> sets = c.sets;
      sets.push_back(std::string("performance.cuda_graphs=") + (graphs ? "true" : "false"));
      SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + c.scene, sets);
      auto w = World::create(s, Backend::Cuda);
      for (int k = 0; k < 400; ++k) w->step();
      if (gc) *gc = w->graph_counts();
      WorldStats st = w->stats();
      return std::make_pair(w->snapshot(), st);
    };
    World::GraphCounts on_counts, off_counts;
    auto [off1, st_off] = run(false, &off_counts);
    auto [off2, st_off2] = run(false, nullptr);
    auto [on, st_on] = run(true, &on_counts);
    const double control = max_position_difference(off1, off2);
    const double diff = max_position_difference(off1, on);
    std::printf("cuda graphs: %lld recorded, %lld replayed of 400 steps; max |dx| graphs vs direct %.3g m, "
                "direct vs direct %.3g m; high-resolution particles %lld vs %lld\n",
                (long long)on_counts.recorded, (long long)on_counts.replayed, diff, control,
                (long long)st_on.per_level[1], (long long)st_off.per_level[1]);
    EXPECT_EQ(off_counts.recorded + off_counts.replayed, 0);
    EXPECT_GT(on_counts.replayed, 200);  // most steps come from graphs
    if (std::isfinite(control)) {
      EXPECT_LE(diff, control + 1e-7);
    } else {  // the two direct runs already flipped a decision (atomics' order in the merge)
      double spacing = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + c.scene, c.sets).spacing;
      expect_close_allowing_flips("cuda graphs vs direct", off1, on, spacing);
    }
    if (control == 0) {  // a deterministic GPU run: the same decisions, the same counts
      EXPECT_EQ(st_on.per_level[0], st_off.per_level[0]);
      EXPECT_EQ(st_on.per_level[1], st_off.per_level[1]);
    }
  }
}

// Two runs of a scene that differ only in speed options (sets_a against sets_b), 100
// steps on the GPU each: a single-scale run must be the same bit for bit (no float
// atomics feed back); the split-and-merge scene, whose merge elects owners and allocates
// particles by atomics, is held to a thousandth of a spacing, or to 1% of the count when
// a decision flipped on rounding. `what` names the comparison in the printed line. With
// exact = false a single-scale run is held to the adaptive run's tolerance too (options
// that may change the compiler's contraction, not only the order of work).
static void expect_same_run(const std::string& what, const std::string& scene, std::vector<std::string> sets_a,
                            std::vector<std::string> sets_b, bool exact = true) {
  const bool adaptive = scene.find("split") != std::string::npos;
  double spacing = 0;
  auto run = [&](std::vector<std::string> sets) {
    if (adaptive) sets.insert(sets.end(), {"resolution.target_count=4000", "adaptivity.decide_interval=10"});
    SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + scene, sets);
    spacing = s.spacing;
    auto w = World::create(s, Backend::Cuda);
    for (int k = 0; k < 100; ++k) w->step();
    return w->snapshot();
  };
  FrameSnapshot a = run(std::move(sets_a)), b = run(std::move(sets_b));
  if (adaptive || !exact) {
    expect_close_allowing_flips(what, a, b, spacing);
  } else {
    ASSERT_EQ(a.count(), b.count());
    const double diff = max_position_difference(a, b);
    std::printf("%s: max |dx| %.3g m (spacing %.3g m)\n", what.c_str(), diff, spacing);
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(diff, 0.0);
  }
}

// expect_same_run of option_a against option_b on the single-scale dam break and on the
// reduced split_merge scene, each with and without CUDA graphs.
static void expect_same_in_both_scenes(const std::string& what, const std::string& option_a,
                                       const std::string& option_b, bool exact = true) {
  for (const char* scene : {"/scenes/tests/dam_break_small.toml", "/scenes/paper/split_merge.toml"}) {
    for (const char* graphs : {"false", "true"}) {
      SCOPED_TRACE(std::string(scene) + ", cuda_graphs " + graphs);
      const std::string g = std::string("performance.cuda_graphs=") + graphs;
      expect_same_run(what + " (cuda_graphs " + graphs + ")", scene, {option_a, g}, {option_b, g}, exact);
    }
  }
}

// Multi-rate time stepping (adaptivity.multi_rate) on the GPU: the second steps of the
// pairs keep the first step's sort, widen the searches by the skin and sum only the fast
// particles, through the neighbour lists and several lanes of this backend ("auto"):
// every fast particle finds exactly its brute-force neighbours (tests/multi_rate_exact.h),
// and the CPU and CUDA runs agree on the counts per level and the density error.
TEST(GpuParity, MultiRateSecondStepsFindEveryNeighbourAndAgreeWithTheCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  {
    auto w = World::create(small_split_merge(SPINDRIFT_SOURCE_DIR, true, {"adaptivity.delta_lambda=0.03"}),
                           Backend::Cuda);
    EXPECT_GT(expect_second_steps_exact(*w, 1000, 1300), 100);
  }
  const BothBackends r = split_merge_on_both({"adaptivity.multi_rate=true"});
  expect_counts_agree(r, "split_merge, multi-rate, after 400 steps");
  std::printf("mean density error cpu %.4f gpu %.4f\n", r.cpu.mean_density_error, r.gpu.mean_density_error);
  EXPECT_NEAR(r.cpu.mean_density_error, r.gpu.mean_density_error, 0.1 * r.cpu.mean_density_error + 1e-4);
}

// performance.fuse_integrate on the GPU: the fused forces-and-integration pass does the
// arithmetic of the two passes (the CPU test FusedIntegration.SameStateBitForBitAsTheTwoPasses
// shows it bit for bit there); on the GPU the compiler may contract differently inside
// one kernel, so after 100 steps positions must agree within a thousandth of a spacing,
// with and without CUDA graphs.
TEST(GpuParity, FusedIntegrationMatchesTwoPasses) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  expect_same_in_both_scenes("fused vs two passes", "performance.fuse_integrate=false",
                             "performance.fuse_integrate=true", /*exact=*/false);
}

// performance.sort = "counting" on the GPU: the atomic ranks arrive in any order, and
// CountingStablePass orders each cell by index, so the particle order is the radix
// sort's and a single-scale run is the same bit for bit. With and without graphs.
TEST(GpuParity, CountingSortMatchesRadixSort) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  expect_same_in_both_scenes("counting vs radix sort", "performance.sort=\"radix\"", "performance.sort=\"counting\"");
}

// performance.team_order on the GPU: the density and force kernels hand particle n - 1 - t
// to thread group t, or t; a particle's sums do not depend on where it runs, so the
// single-scale run is the same bit for bit (the split-and-merge scene, whose merge elects
// owners by atomics, within its tolerance). With and without graphs.
TEST(GpuParity, TeamOrderLastFirstMatchesForward) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  expect_same_in_both_scenes("last_first vs forward", "performance.team_order=\"forward\"",
                             "performance.team_order=\"last_first\"");
}

// performance.team_groups on the GPU: thread group t takes particle order[t], the
// particles next to a wall (or with at least 20 neighbours in the last step) first; a
// schedule only, so the single-scale run is the same bit for bit (split-and-merge within
// its tolerance). With and without graphs.
TEST(GpuParity, TeamGroupsMatchTheSortedOrder) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  expect_same_in_both_scenes("walls first vs sorted order", "performance.team_groups=\"none\"",
                             "performance.team_groups=\"walls\"");
  expect_same_in_both_scenes("neighbour groups vs sorted order", "performance.team_groups=\"none\"",
                             "performance.team_groups=\"neighbors\"");
}

// performance.neighbor_list on the GPU: each lane of the force pass reads the neighbours
// its lane of the density pass listed, in the order it found them, so a single-scale
// run is the same bit for bit as with the search at the same lanes. One lane and "auto"
// (4 on an H100 at these sizes), with and without graphs; 24 slots leave part of the
// lanes searching again.
TEST(GpuParity, NeighborListMatchesTheSearch) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* scene : {"/scenes/tests/dam_break_small.toml", "/scenes/paper/split_merge.toml"}) {
    for (const char* graphs : {"false", "true"}) {
      for (const char* lanes : {"1", "\"auto\""}) {
        for (int slots : {24, 96}) {
          const std::string what = "neighbour list " + std::to_string(slots) + " vs search (cuda_graphs " + graphs +
                                   ", lanes " + lanes + ")";
          SCOPED_TRACE(std::string(scene) + ": " + what);
          const std::string g = std::string("performance.cuda_graphs=") + graphs;
          const std::string l = std::string("performance.lanes_per_particle=") + lanes;
          expect_same_run(what, scene, {"performance.neighbor_list=0", g, l},
                          {"performance.neighbor_list=" + std::to_string(slots), g, l});
        }
      }
    }
  }
}

// neighbor_list "auto" on the GPU (39th session): worlds of several lanes per particle
// that do not use the row bits get a list of 16-32 slots per lane
// (SceneConfig::auto_list_slots_cuda), so the default run must be the search's
// (neighbor_list = 0) at the same lanes, with and without graphs (bit for bit on the
// dam break, split_merge within expect_same_run's flip-tolerant comparison); and the
// world must really hold the list ("neighbour list" among its buffers, a whole number of
// slots per particle of capacity and at least 16 per lane at its lanes), which one lane
// does not.
TEST(GpuParity, AutoNeighborListOnSmallScenesMatchesTheSearch) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* scene : {"/scenes/tests/dam_break_small.toml", "/scenes/paper/split_merge.toml"}) {
    for (const char* graphs : {"false", "true"}) {
      SCOPED_TRACE(std::string(scene) + ", cuda_graphs " + graphs);
      const std::string g = std::string("performance.cuda_graphs=") + graphs;
      expect_same_run(std::string("auto list vs search (cuda_graphs ") + graphs + ")", scene,
                      {"performance.neighbor_list=0", g}, {g});
    }
    for (const char* lanes : {"1", "4"}) {
      SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + scene,
                                 {std::string("performance.lanes_per_particle=") + lanes});
      auto w = World::create(s, Backend::Cuda);
      size_t list = 0;
      for (const auto& [name, b] : w->device_bytes_by_buffer())
        if (name == "neighbour list") list += b;
      SCOPED_TRACE(std::string(scene) + ", lanes " + lanes);
      if (std::string(lanes) == "1") {
        EXPECT_EQ(list, 0u);
      } else {
        ASSERT_GT(list, 0u);
        const size_t per = 4 * w->capacity();
        EXPECT_EQ(list % per, 0u);
        EXPECT_GE(list / per, size_t(16 * 4));
        EXPECT_LE(list, size_t(SceneConfig::kAutoListMaxBytes));
      }
    }
  }
}

// performance.neighbor_list = "row_bits" on the GPU: the force pass visits the row bits
// the density pass set, in the search's order, so a single-scale run is the same bit for
// bit as with the search at one lane, with and without graphs. Both small single-scale
// scenes, with the bits' search cells of h / 2 (the dam break with the pillar has
// particles whose bits overflow and search).
TEST(GpuParity, NeighborRowBitsMatchTheSearch) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* scene : {"/scenes/tests/dam_break_small.toml", "/scenes/paper/low_res.toml"}) {
    for (const char* graphs : {"false", "true"}) {
      SCOPED_TRACE(std::string(scene) + ", cuda_graphs " + graphs);
      const std::string g = std::string("performance.cuda_graphs=") + graphs;
      const std::string c = "performance.cells_per_h=2";  // the bits' cells of h / 2
      expect_same_run(std::string("row bits vs search (cuda_graphs ") + graphs + ")", scene,
                      {"performance.neighbor_list=0", "performance.lanes_per_particle=1", c, g},
                      {"performance.neighbor_list=\"row_bits\"", c, g});
    }
  }
}

// The neighbour list on a mixed-scale state, exactly, on the GPU
// (tests/neighbor_list_exact.h; the CPU runs the same check in test_physics).
TEST(GpuParity, NeighborListExactOnAMixedScaleState) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  expect_neighbor_list_exact_on_mixed_scale_state(Backend::Cuda);
}

// The staged density pass on the GPU: the same state bit for bit as the global search,
// with staged and globally searched tiles both present (tests/staged_exact.h; the CPU
// runs the same check in test_physics).
TEST(GpuParity, StagedSearchExactOnTheGpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  expect_staged_search_exact(Backend::Cuda);
}

// performance.heavy_lanes on the GPU: the coarse particles next to fine ones in launches
// of their own with 16 lanes change only the order of their sums (the CPU test
// HeavyLanes.SameStateWithOneLaneAndRoundingWithTwo shows the partition exact), so after
// 100 steps of the split-and-merge scene positions agree within a thousandth of a
// spacing, with and without graphs (or the counts, if a decision flipped on rounding).
TEST(GpuParity, HeavyLanesChangeOnlyRounding) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* graphs : {"false", "true"}) {
    SCOPED_TRACE(std::string("cuda_graphs ") + graphs);
    const std::string g = std::string("performance.cuda_graphs=") + graphs;
    expect_same_run(std::string("heavy lanes 16 vs off (cuda_graphs ") + graphs + ")", "/scenes/paper/split_merge.toml",
                    {"performance.heavy_lanes=0", g}, {"performance.heavy_lanes=16", g});
  }
}

// Checkpoints written on the GPU (World::save_state, what `spindrift run` stores every
// checkpoint.every_frames frames): restored into a new CUDA world, the run continues as
// the one it was saved from (bit for bit single-scale; the split-and-merge scene within
// its tolerance, since its merge elects owners by atomics); restored into a CPU world
// (`spindrift run --resume DIR --backend cpu`), it continues within the parity
// tolerances of the tests above: positions within 5% of a spacing single-scale, and for
// split_merge the counts per level of expect_counts_agree and a median difference of
// the particles both hold within a hundredth of a spacing. Saved at step 400 (the
// reduced split_merge scene's first splits come between steps 250 and 400: 72 fine
// particles at 400 on the CPU), then 150 steps more, with 15 decisions.
TEST(GpuParity, GpuCheckpointResumesOnBothBackends) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device";
  register_builtin_strategies(StrategyRegistry::global());
  struct Case {
    const char* scene;
    std::vector<std::string> sets;
  };
  const std::vector<Case> cases = {
      {"/scenes/tests/dam_break_small.toml", {}},
      {"/scenes/paper/split_merge.toml", {"resolution.target_count=4000", "adaptivity.decide_interval=10"}}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.scene);
    const bool adaptive = std::string(c.scene).find("split") != std::string::npos;
    const SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + c.scene, c.sets);
    auto original = World::create(s, Backend::Cuda);
    for (int k = 0; k < 400; ++k) original->step();
    if (adaptive) EXPECT_GT(original->stats().per_level[1], 0) << "nothing had split when the state was saved";
    const WorldState saved = original->save_state();
    auto on_gpu = World::create(s, Backend::Cuda);
    auto on_cpu = World::create(s, Backend::Cpu);
    on_gpu->restore_state(saved);
    on_cpu->restore_state(saved);
    EXPECT_EQ(on_gpu->steps(), original->steps());
    EXPECT_EQ(on_cpu->steps(), original->steps());
    for (int k = 0; k < 150; ++k) {
      original->step();
      on_gpu->step();
      on_cpu->step();
    }
    EXPECT_DOUBLE_EQ(on_gpu->time(), original->time());
    EXPECT_DOUBLE_EQ(on_cpu->time(), original->time());
    const FrameSnapshot a = original->snapshot(), g = on_gpu->snapshot(), p = on_cpu->snapshot();
    if (!adaptive) {
      ASSERT_EQ(g.count(), a.count());
      ASSERT_EQ(p.count(), a.count());
      const double dg = max_position_difference(a, g), dp = max_position_difference(a, p);
      std::printf("resumed from a GPU checkpoint: on the GPU max |dx| %.3g m, on the CPU %.3g m (%.3g spacings)\n", dg,
                  dp, dp / s.spacing);
      EXPECT_EQ(dg, 0.0);
      EXPECT_LT(dp, 0.05 * s.spacing);
      continue;
    }
    expect_close_allowing_flips("resumed on the GPU", a, g, s.spacing);
    expect_counts_agree({on_cpu->stats(), original->stats()}, "resumed on the CPU vs the original GPU run");
    const SharedDifference sd = shared_id_difference(p, a);
    std::printf("resumed on the CPU: %zu of %zu particles shared, median |dx| %.3g m, max %.3g m (spacing %.3g m)\n",
                sd.shared, a.count(), sd.median, sd.max, s.spacing);
    EXPECT_GE(double(sd.shared), 0.95 * double(std::min(a.count(), p.count())));
    EXPECT_LT(sd.median, 1e-2 * s.spacing);
  }
}
