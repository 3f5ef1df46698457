// Physics of the single-scale engine on the CPU backend: a resting water column
// (hydrostatic profile, decay, no leaks, density error) and a small dam break (exact mass
// conservation, monotone front behind the Ritter bound, comparison with Martin & Moyce).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/algo/sort_scan.h"
#include "core/config/scene.h"
#include "core/exec/cpu_exec.h"
#include "core/memory/buffer.h"
#include "core/physics/sph_passes.h"
#include "core/sim/probes.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
#include "tests/launches_of.h"
#include "tests/neighbor_list_exact.h"
#include "tests/same_bits.h"
#include "tests/staged_exact.h"

using namespace sph;

#ifndef SPINDRIFT_SOURCE_DIR
#define SPINDRIFT_SOURCE_DIR "."
#endif

namespace {
std::string scene_path(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

double kinetic_energy(const FrameSnapshot& f) {
  double e = 0;
  for (size_t i = 0; i < f.count(); ++i) {
    double v2 = 0;
    for (int a = 0; a < 3; ++a) v2 += double(f.velocity[3 * i + a]) * f.velocity[3 * i + a];
    e += 0.5 * f.mass[i] * v2;
  }
  return e;
}

void run_until(World& w, double t) {
  while (w.time() + 1e-9 < t) w.step();
}

// Martin & Moyce (1952) front data: (T, Z) pairs from the shared validation file.
std::vector<std::pair<double, double>> martin_moyce() {
  std::vector<std::pair<double, double>> d;
  // Experimental data (Martin and Moyce 1952, surge front of a square column), in the
  // tree so that the comparison runs on every machine; its provenance is in its header.
  std::ifstream in(scene_path("tests/data/martin_moyce_1952_n2_1_square_front.csv"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 'T') continue;
    std::stringstream ss(line);
    double T, Z;
    char c;
    if (ss >> T >> c >> Z) d.push_back({T, Z});
  }
  return d;
}
}  // namespace

TEST(RestingColumn, HydrostaticNoLeaksAndDecay) {
  SceneConfig s = load_scene(scene_path("scenes/tests/resting_column.toml"), {"resolution.spacing=0.0125"});
  auto w = World::create(s, Backend::Cpu);
  run_until(*w, 0.15);
  double ke_early = kinetic_energy(w->snapshot());
  run_until(*w, 0.6);
  FrameSnapshot f = w->snapshot();
  const size_t n = f.count();
  ASSERT_GT(n, 5000u);

  // No particle leaves the tank.
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      ASSERT_GE(f.position[3 * i + a], s.domain_min[a] - 1e-6) << "particle " << f.id[i];
      ASSERT_LE(f.position[3 * i + a], s.domain_max[a] + 1e-6) << "particle " << f.id[i];
    }
  // Motion decays and stays small.
  double ke_late = kinetic_energy(f);
  EXPECT_LT(ke_late, ke_early);
  double vmax = 0, v2sum = 0;
  for (size_t i = 0; i < n; ++i) {
    double v2 = double(f.velocity[3 * i]) * f.velocity[3 * i] + double(f.velocity[3 * i + 1]) * f.velocity[3 * i + 1] +
                double(f.velocity[3 * i + 2]) * f.velocity[3 * i + 2];
    v2sum += v2;
    vmax = std::max(vmax, std::sqrt(v2));
  }
  double vrms = std::sqrt(v2sum / n);
  std::printf("resting column at 0.6 s: rms speed %.4f m/s, max %.4f m/s\n", vrms, vmax);
  EXPECT_LT(vrms, 0.03) << "a resting column should stay at rest (m/s)";
  EXPECT_LT(vmax, 0.3) << "no particle should be ejected (m/s)";

  // The force of the fluid on the tank (the force probe's computation) carries the
  // column's weight: it is the reaction of the boundary terms of ForcesPass.
  // Averaged over 0.1 s: the column still breathes vertically by about 15%.
  std::vector<double> forces(3, 0.0);
  const int samples = 40;
  for (int k = 0; k < samples; ++k) {
    for (int q = 0; q < 10; ++q) w->step();
    auto fo = w->object_forces();
    for (int a = 0; a < 3; ++a) forces[a] += fo[a] / samples;
  }
  double weight = 0;
  for (float m : f.mass) weight += m * 9.81;
  std::printf("resting column: fluid force on tank (%.2f, %.2f, %.2f) N, weight %.2f N\n", forces[0], forces[1],
              forces[2], weight);
  EXPECT_NEAR(-forces[1], weight, 0.05 * weight);
  EXPECT_LT(std::fabs(forces[0]), 0.02 * weight);
  EXPECT_LT(std::fabs(forces[2]), 0.02 * weight);

  WorldStats st = w->stats();
  EXPECT_LT(st.mean_density_error, 0.01);
  RecordProperty("mean_density_error", std::to_string(st.mean_density_error));

  // Pressure against depth: mean particle pressure in depth bins, least-squares line.
  double top = 0;
  for (size_t i = 0; i < n; ++i) top = std::max(top, double(f.position[3 * i + 1]));
  top += 0.5 * s.spacing;
  std::vector<double> X, Y;
  const double bin = 0.03;
  for (double y0 = 2 * s.spacing; y0 + bin < top - 2 * s.spacing; y0 += bin) {
    double ps = 0, ds = 0;
    int c = 0;
    for (size_t i = 0; i < n; ++i) {
      double y = f.position[3 * i + 1];
      if (y >= y0 && y < y0 + bin) {
        ps += f.pressure[i];
        ds += top - y;
        ++c;
      }
    }
    ASSERT_GT(c, 50);
    X.push_back(ds / c);
    Y.push_back(ps / c);
  }
  double mx = 0, my = 0;
  for (size_t k = 0; k < X.size(); ++k) mx += X[k], my += Y[k];
  mx /= X.size();
  my /= X.size();
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t k = 0; k < X.size(); ++k) {
    sxy += (X[k] - mx) * (Y[k] - my);
    sxx += (X[k] - mx) * (X[k] - mx);
    syy += (Y[k] - my) * (Y[k] - my);
  }
  double slope = sxy / sxx, r2 = sxy * sxy / (sxx * syy);
  double ratio = slope / (s.rho0 * 9.81);
  std::printf("resting column: dp/dd = %.1f Pa/m, rho g = %.1f, ratio %.3f, R^2 %.4f, mean density error %.3f%%\n",
              slope, s.rho0 * 9.81, ratio, r2, 100 * st.mean_density_error);
  RecordProperty("pressure_slope_ratio", std::to_string(ratio));
  EXPECT_GT(r2, 0.98) << "pressure must grow linearly with depth";
  EXPECT_NEAR(ratio, 1.0, 0.02) << "pressure must match rho g d within 2%";
}

TEST(DamBreak, MassConservedFrontMonotoneBehindRitterAndNearMartinMoyce) {
  SceneConfig s = load_scene(scene_path("scenes/tests/dam_break_small.toml"));
  auto w = World::create(s, Backend::Cpu);
  const double a = 0.2, g = 9.81, h0 = 0.2, x0 = 0.2;
  FrameSnapshot f0 = w->snapshot();
  double mass0 = 0;
  for (float m : f0.mass) mass0 += m;
  const auto mm = martin_moyce();
  ASSERT_GE(mm.size(), 20u) << "tests/data/martin_moyce_1952_n2_1_square_front.csv is missing or unreadable";
  double prev_front = 0, err2 = 0;
  int cmp = 0;
  for (int k = 1; k <= 25; ++k) {
    run_until(*w, 0.01 * k);
    FrameSnapshot f = w->snapshot();
    double mass = 0;
    for (float m : f.mass) mass += m;
    ASSERT_EQ(f.count(), f0.count());
    ASSERT_EQ(mass, mass0) << "total mass must be exactly constant";
    double front = probe_front(f, 0, 1, 6);
    EXPECT_GE(front, prev_front - 0.5 * s.spacing) << "front retreats at t = " << w->time();
    prev_front = std::max(prev_front, front);
    double ritter = x0 + 2.0 * std::sqrt(g * h0) * w->time() + 0.5 * s.spacing;
    EXPECT_LE(front, ritter) << "front ahead of the dry-bed Ritter bound at t = " << w->time();
    double T = w->time() * std::sqrt(g / a), Z = front / a;
    // Martin & Moyce by linear interpolation in T.
    for (size_t q = 1; q < mm.size(); ++q)
      if (mm[q - 1].first <= T && T <= mm[q].first && T > 0.5) {
        double u = (T - mm[q - 1].first) / (mm[q].first - mm[q - 1].first);
        double Zr = mm[q - 1].second + u * (mm[q].second - mm[q - 1].second);
        err2 += (Z - Zr) * (Z - Zr) / (Zr * Zr);
        ++cmp;
        break;
      }
  }
  ASSERT_GT(cmp, 5);
  double rms = std::sqrt(err2 / cmp);
  std::printf("dam break: RMS relative front error against Martin & Moyce = %.1f%% over %d samples\n", 100 * rms,
              cmp);
  RecordProperty("martin_moyce_rms_error", std::to_string(rms));
  EXPECT_LT(rms, 0.2);
}

// A single-scale dam break and a small split-and-merge scene that splits from the first
// steps (surface-only criterion, a decision every step).
const char* const kSingleAndAdaptive[] = {"scenes/tests/dam_break_small.toml", "scenes/paper/split_merge.toml"};
static SceneConfig load_small(const std::string& rel, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> sets;
  if (rel.find("split") != std::string::npos)
    sets = {"resolution.target_count=4000", "adaptivity.decide_interval=1", "strategies.split.type=surface_only"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return load_scene(scene_path(rel), sets);
}

// performance.cells_per_h (level-0 search cells of h_L / c) changes which candidates a
// particle visits, never which neighbours it finds: the neighbour counts are identical
// and densities agree to rounding at t = 0; after 100 steps of a dam break, positions
// still agree to a thousandth of a spacing. Also on a split-and-merge scene, where the
// level-1 occupancy mask must reach c cells.
// performance.cells_per_h, lanes_per_particle and lane_split change the order of the
// neighbour sums only: the same neighbours, densities within rounding, trajectories within
// 1e-3 spacings.
TEST(SearchTuning, CellsPerHAndLanesChangeOnlyRounding) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    SceneConfig base = load_small(rel);
    base.cells_per_h = 1;  // the reference: cells of h_L (the default is 2)
    auto ref = World::create(base, Backend::Cpu);
    const int steps = adaptive ? 60 : 100;
    FrameSnapshot r0 = ref->snapshot();
    for (int k = 0; k < steps; ++k) ref->step();
    FrameSnapshot r1 = ref->snapshot();
    struct Variant {
      int cells_per_h, lanes;
      bool rows = false;  // performance.lane_split = "rows"
    };
    std::vector<float> shared_rows;  // densities at t = 0 with cells of h / 2, 4 lanes sharing rows
    for (Variant v : {Variant{2, 1}, Variant{3, 1}, Variant{1, 4}, Variant{2, 4}, Variant{2, 4, true}}) {
      SCOPED_TRACE("cells_per_h " + std::to_string(v.cells_per_h) + ", lanes " + std::to_string(v.lanes) +
                   (v.rows ? ", lanes take rows" : ""));
      SceneConfig s = base;
      s.cells_per_h = v.cells_per_h;
      s.lanes_per_particle = v.lanes;
      s.lane_split_rows = v.rows;
      auto w = World::create(s, Backend::Cpu);
      // The sort order follows the cells, so particles are matched by id.
      auto by_id = [](const FrameSnapshot& f) {
        std::map<int64_t, size_t> m;
        for (size_t i = 0; i < f.count(); ++i) m[f.id[i]] = i;
        return m;
      };
      FrameSnapshot a0 = w->snapshot();
      ASSERT_EQ(a0.count(), r0.count());
      auto m0 = by_id(r0);
      size_t rounded = 0;  // densities not bit for bit the reference's: the sums' order changed
      for (size_t i = 0; i < a0.count(); ++i) {
        const size_t j = m0.at(a0.id[i]);
        ASSERT_EQ(a0.neighbors[i], r0.neighbors[j]) << "particle id " << a0.id[i];
        ASSERT_NEAR(a0.density[i], r0.density[j], 1e-5 * s.rho0) << "particle id " << a0.id[i];
        rounded += a0.density[i] != r0.density[j];
      }
      // The option took effect: finer search cells take more cell-range memory; lanes
      // split each sum into partial sums, which rounds differently somewhere.
      if (v.cells_per_h > 1) EXPECT_GT(w->device_bytes(), ref->device_bytes());
      if (v.lanes > 1) EXPECT_GT(rounded, 0u);
      // Whole rows per lane sum in another order than lanes sharing each row.
      if (v.cells_per_h == 2 && v.lanes == 4) {
        if (!v.rows) shared_rows = a0.density;
        else EXPECT_NE(a0.density, shared_rows);
      }
      for (int k = 0; k < steps; ++k) w->step();
      FrameSnapshot a1 = w->snapshot();
      if (adaptive) {
        // Split decisions may flip on rounding; the counts per level stay close.
        WorldStats sa = w->stats(), sr = ref->stats();
        EXPECT_GT(sr.per_level[1], 0);
        EXPECT_NEAR(double(sa.per_level[1]), double(sr.per_level[1]), 0.05 * sr.per_level[1] + 16);
        continue;
      }
      ASSERT_EQ(a1.count(), r1.count());
      auto m1 = by_id(r1);
      double max_dx = 0;
      for (size_t i = 0; i < a1.count(); ++i) {
        const size_t j = m1.at(a1.id[i]);
        double d2 = 0;
        for (int a = 0; a < 3; ++a) d2 += std::pow(double(a1.position[3 * i + a]) - r1.position[3 * j + a], 2);
        max_dx = std::max(max_dx, std::sqrt(d2));
      }
      EXPECT_LT(max_dx, 1e-3 * s.spacing);
    }
  }
}

using spindrift_test::launches_of;

// Two runs that must agree bit for bit: the same particles in the same order, with the
// same positions, velocities, densities, blend weights and states.
static void expect_same_state(const FrameSnapshot& a, const FrameSnapshot& b) {
  ASSERT_EQ(a.count(), b.count());
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.velocity, b.velocity);
  EXPECT_EQ(a.density, b.density);
  EXPECT_EQ(a.blend, b.blend);
  EXPECT_EQ(a.state, b.state);
}

// performance.fuse_integrate: where nothing runs between the forces and the integration,
// the fused pass does the same arithmetic as the two passes, so the state is the same bit
// for bit, on a single-scale dam break and on a split-and-merge scene whose decisions
// (every 5th step) run the two passes. The launch tally shows which path ran: with fusion
// the single-scale run never launches an integration pass, without it every step does.
TEST(FusedIntegration, SameStateBitForBitAsTheTwoPasses) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    SceneConfig base = load_small(rel);
    if (adaptive) base.adaptivity.decide_interval = 5;
    FrameSnapshot f[2];
    std::map<std::string, int> launches[2];
    int64_t fine = 0;
    for (int fused = 0; fused < 2; ++fused) {
      SceneConfig s = base;
      s.fuse_integrate = fused == 1;
      auto w = World::create(s, Backend::Cpu);
      launches[fused] = launches_of(*w, 60);
      f[fused] = w->snapshot();
      fine = w->stats().per_level[1];
    }
    if (adaptive) EXPECT_GT(fine, 0);  // splits and blending happened
    EXPECT_EQ(launches[0]["forces and integrate"], 0);
    EXPECT_EQ(launches[0]["integrate"], 60);
    if (adaptive) {  // the 12 deciding steps run the two passes
      EXPECT_EQ(launches[1]["forces and integrate"], 48);
      EXPECT_EQ(launches[1]["integrate"], 12);
    } else {
      EXPECT_EQ(launches[1]["forces and integrate"], 60);
      EXPECT_EQ(launches[1]["integrate"], 0);
    }
    ASSERT_NO_FATAL_FAILURE(expect_same_state(f[0], f[1]));
  }
}

// performance.sort = "counting" puts the particles in the same order as the stable radix
// sort (CountingStablePass orders each cell by index), so whole runs are the same bit for
// bit: a single-scale dam break, and a split-and-merge scene whose removed parents leave
// at the sort (Lambda reaches 0 about 50 steps after the first splits). On this backend
// the atomic ranks mostly arrive in index order (static OpenMP chunks); the shuffled
// order is CountingSort.PassesGiveTheStableSortOrder's and KeysRanksFeedThePlacement's.
TEST(CountingSort, SameStateBitForBitAsTheRadixSort) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    SceneConfig base = load_small(rel);
    FrameSnapshot f[2];
    WorldStats st[2];
    int64_t n0 = 0;
    const int steps = adaptive ? 80 : 60;
    for (int counting = 0; counting < 2; ++counting) {
      SceneConfig s = base;
      s.counting_sort = counting == 1;
      auto w = World::create(s, Backend::Cpu);
      n0 = w->stats().count;
      std::map<std::string, int> launches = launches_of(*w, steps);
      // the option took effect: one sort per step, by the sort it names
      EXPECT_EQ(launches["radix sort (CUB)"], counting ? 0 : steps);
      EXPECT_EQ(launches["counting place"], counting ? steps : 0);
      f[counting] = w->snapshot();
      st[counting] = w->stats();
    }
    if (adaptive) {
      EXPECT_GT(st[0].per_level[1], 0);
      // Every split adds 8 and every merge 1 until their sources leave: fewer live
      // particles than that means removed particles went through the sort.
      EXPECT_LT(st[0].count, n0 + 8 * st[0].splits + st[0].merges);
    }
    EXPECT_EQ(st[0].splits, st[1].splits);
    EXPECT_EQ(st[0].merges, st[1].merges);
    EXPECT_EQ(st[0].per_level[1], st[1].per_level[1]);
    ASSERT_NO_FATAL_FAILURE(expect_same_state(f[0], f[1]));  // the same order too
  }
}

// performance.neighbor_list: the force pass reads the neighbours the density pass listed,
// each lane of a team its own, the same j in the same order, so the state is the same
// bit for bit as with the search at the same lanes. With as many slots per lane as the
// median count, about half the lanes have more neighbours than fit and search again
// (both kinds are checked to occur); with 256 slots nearly every lane reads its list.
// The adaptive scene decides every 5 steps, so both the two passes and the fused one run.
// One lane, four lanes, and two lanes with the heavy particles apart on eight.
TEST(NeighborList, SameStateBitForBitAsTheSearch) {
  register_builtin_strategies(StrategyRegistry::global());
  struct Lanes {
    int lanes, heavy;
  };
  for (const char* rel : kSingleAndAdaptive) {
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    for (Lanes L : {Lanes{1, 0}, Lanes{4, 0}, Lanes{2, 8}}) {
      if (L.heavy > 0 && !adaptive) continue;
      SCOPED_TRACE(std::string(rel) + ", lanes " + std::to_string(L.lanes) + ", heavy lanes " +
                   std::to_string(L.heavy));
      SceneConfig base = load_small(rel);
      base.lanes_per_particle = L.lanes;
      base.heavy_lanes = L.heavy;
      if (adaptive) base.adaptivity.decide_interval = 5;  // the fused pass between decisions
      int slots[3] = {0, 0, 256};
      FrameSnapshot f[3];
      WorldStats st[3];
      size_t bytes[3];
      for (int v = 0; v < 3; ++v) {
        SceneConfig s = base;
        s.neighbor_list = slots[v];
        auto w = World::create(s, Backend::Cpu);
        for (int k = 0; k < (adaptive ? 80 : 60); ++k) w->step();
        f[v] = w->snapshot();
        st[v] = w->stats();
        bytes[v] = w->device_bytes();
        if (v == 0) {  // slots for the median count (with the particle itself) per lane
          std::vector<int32_t> n = f[0].neighbors;
          ASSERT_FALSE(n.empty());
          std::nth_element(n.begin(), n.begin() + n.size() / 2, n.end());
          slots[1] = std::max(8, L.lanes * ((n[n.size() / 2] + 1) / L.lanes));
        }
      }
      int fits = 0, over = 0;  // whole particles as a proxy for lanes: some of each
      for (int32_t n : f[0].neighbors) (n + 1 <= slots[1] ? fits : over) += 1;
      EXPECT_GT(fits, 0);
      EXPECT_GT(over, 0);
      if (adaptive) EXPECT_GT(st[0].per_level[1], 0);
      for (int v = 1; v < 3; ++v) {
        SCOPED_TRACE("slots " + std::to_string(slots[v]));
        EXPECT_EQ(st[0].splits, st[v].splits);
        EXPECT_EQ(st[0].merges, st[v].merges);
        EXPECT_EQ(f[0].neighbors, f[v].neighbors);
        ASSERT_NO_FATAL_FAILURE(expect_same_state(f[0], f[v]));
      }
      // The list is allocated only when asked for: 4 bytes per slot and particle of capacity.
      EXPECT_GE(bytes[2] - bytes[0], size_t(256) * 4 * f[0].count());
    }
  }
}

// performance.neighbor_list = "row_bits": the force pass visits the neighbours the
// density pass recorded as row bits (in the reorder's free scratch, so no memory of its
// own), in the search's order: the same state bit for bit as the search at one lane,
// with the fused forces-and-integration pass and the separate one. The dam break and
// the dam break with the pillar (low_res, reduced), with search cells of h / 2, where
// nearly every particle's neighbours fit the bits (the splash puts some beyond them: they
// search). An adaptive scene is refused, naming the key.
TEST(NeighborRowBits, SameStateBitForBitAsTheSearch) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : {"scenes/tests/dam_break_small.toml", "scenes/paper/low_res.toml"}) {
    for (const char* fuse : {"true", "false"}) {
      SCOPED_TRACE(std::string(rel) + ", fuse_integrate " + fuse);
      // Search cells of h / 2, which the bits need (the scenes' default cells of h are refused).
      std::vector<std::string> sets = {std::string("performance.fuse_integrate=") + fuse, "performance.cells_per_h=2"};
      if (std::string(rel).find("low_res") != std::string::npos) sets.push_back("resolution.target_count=6000");
      FrameSnapshot f[2];
      size_t bytes[2];
      for (int v = 0; v < 2; ++v) {
        std::vector<std::string> s = sets;
        s.push_back(v ? "performance.neighbor_list=\"row_bits\"" : "performance.neighbor_list=0");
        s.push_back("performance.lanes_per_particle=1");
        auto w = World::create(load_small(rel, s), Backend::Cpu);
        for (int k = 0; k < 150; ++k) w->step();
        f[v] = w->snapshot();
        bytes[v] = w->device_bytes();
      }
      EXPECT_EQ(f[0].neighbors, f[1].neighbors);
      ASSERT_NO_FATAL_FAILURE(expect_same_state(f[0], f[1]));
      EXPECT_EQ(bytes[0], bytes[1]);  // the scratch holds the bits
    }
  }
  try {
    World::create(load_small("scenes/paper/split_merge.toml", {"performance.neighbor_list=\"row_bits\""}),
                  Backend::Cpu);
    ADD_FAILURE() << "an adaptive scene with row bits was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("performance.neighbor_list"), std::string::npos) << e.what();
  }
  // A SceneConfig made in code with lanes the bits cannot serve (the loader refuses it).
  SceneConfig lanes4 = load_small("scenes/tests/dam_break_small.toml",
                                  {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=2"});
  lanes4.lanes_per_particle = 4;
  try {
    World::create(lanes4, Backend::Cpu);
    ADD_FAILURE() << "row bits with 4 lanes per particle were accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lanes_per_particle"), std::string::npos) << e.what();
  }
}

// The same on a restored mixed-scale state without decisions (tests/neighbor_list_exact.h):
// every step takes the fused forces-and-integration pass, also with heavy lanes.
TEST(NeighborList, ExactOnARestoredMixedScaleState) { expect_neighbor_list_exact_on_mixed_scale_state(Backend::Cpu); }

// The staged density pass (performance.staged_search) against the global search, bit for
// bit, with and without the neighbour list (tests/staged_exact.h; CUDA in test_gpu_parity).
TEST(StagedSearch, SameStateBitForBitAsTheGlobalSearch) { expect_staged_search_exact(Backend::Cpu); }

// performance.boundary_cells_per_h = 2: wall cells of h / 2 visit the same wall
// particles within reach in another order, so the sums differ only by rounding: after 80
// steps of the small dam break every particle is within a thousandth of a spacing of the
// run with cells of h, and the wall grid has 8 times the cells (its offsets' bytes).
TEST(BoundaryCells, HalfCellsChangeOnlyRounding) {
  const std::string scene = std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml";
  FrameSnapshot f[2];
  size_t bytes[2] = {0, 0};
  double spacing = 0;
  for (int c = 0; c < 2; ++c) {
    SceneConfig s = load_scene(scene, {"performance.boundary_cells_per_h=" + std::to_string(c + 1)});
    spacing = s.spacing;
    auto w = World::create(s, Backend::Cpu);
    for (int k = 0; k < 80; ++k) w->step();
    f[c] = w->snapshot();
    for (const auto& [name, b] : w->device_bytes_by_buffer())
      if (name == "boundary grid offsets") bytes[c] = b;
  }
  ASSERT_EQ(f[0].count(), f[1].count());
  ASSERT_EQ(f[0].id, f[1].id);
  double worst = 0, moved = 0;
  for (size_t i = 0; i < f[0].position.size(); ++i) {
    worst = std::max(worst, std::fabs(double(f[0].position[i]) - double(f[1].position[i])));
    moved = std::max(moved, std::fabs(double(f[0].velocity[i])));
  }
  EXPECT_LT(worst, 1e-3 * spacing);
  EXPECT_GT(moved, 0.1);  // the fluid moved
  EXPECT_GT(bytes[1], 6 * bytes[0]);
}

// A scene and its --set overrides, for expect_same_bits_with.
struct BitCase {
  const char* scene;
  std::vector<std::string> sets;
};
// Each case run twice on the CPU backend for `steps` steps, with set_a and with set_b
// added to its overrides: the same particles with the same positions, velocities and
// densities bit for bit.
static void expect_same_bits_with(const std::vector<BitCase>& cases, const std::string& set_a,
                                  const std::string& set_b, int steps) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const BitCase& c : cases) {
    SCOPED_TRACE(c.scene);
    FrameSnapshot f[2];
    for (int k = 0; k < 2; ++k) {
      std::vector<std::string> sets = c.sets;
      sets.push_back(k ? set_b : set_a);
      auto w = World::create(load_scene(std::string(SPINDRIFT_SOURCE_DIR) + c.scene, sets), Backend::Cpu);
      for (int s = 0; s < steps; ++s) w->step();
      f[k] = w->snapshot();
    }
    ASSERT_EQ(f[0].count(), f[1].count());
    EXPECT_EQ(f[0].id, f[1].id);
    EXPECT_TRUE(same_bits(f[0].position, f[1].position));
    EXPECT_TRUE(same_bits(f[0].velocity, f[1].velocity));
    EXPECT_TRUE(same_bits(f[0].density, f[1].density));
  }
}

// performance.boundary_skip: a particle whose cell has no wall particle within reach
// skips the walk of the wall grid, which would have visited only empty cells, so the
// state is the same bit for bit with it off: the small dam break, the paper's column at
// about 30k particles (whose interior cells are far from every wall), and split-and-merge
// with the default supports and with "gather" ones (fine particles then search the fine
// walls with up to h_L, the larger reach of near_flags).
TEST(BoundarySkip, SameStateBitForBitAsWalkingEverywhere) {
  expect_same_bits_with(
      {{"/scenes/tests/dam_break_small.toml", {}},
       {"/scenes/paper/high_res.toml", {"resolution.target_count=30000"}},
       {"/scenes/paper/split_merge.toml",
        {"resolution.target_count=4000", "adaptivity.decide_interval=5", "strategies.split.type=\"surface_only\""}},
       {"/scenes/paper/split_merge.toml",
        {"resolution.target_count=4000", "adaptivity.decide_interval=5", "strategies.split.type=\"surface_only\"",
         "physics.density_kernel=\"cubic_spline\"", "physics.mixed_kernel=\"gather\""}}},
      "performance.boundary_skip=false", "performance.boundary_skip=true", 80);
}

// performance.team_order: the density and force passes hand the particles to their
// threads from the last ("last_first") or from the first ("forward"); a particle's sums
// do not depend on that, so the states are the same bit for bit (split_merge, where
// "auto" is last_first, with a decision every 5 steps, once more with the heavy
// particles in launches of their own, and the small dam break, with 4 lanes per
// particle). A wrong mapping (a particle skipped, done twice or read past the end)
// changes the state.
TEST(TeamOrder, LastFirstSameStateBitForBitAsForward) {
  expect_same_bits_with(
      {{"/scenes/paper/split_merge.toml", {"resolution.target_count=4000", "adaptivity.decide_interval=5"}},
       {"/scenes/paper/split_merge.toml",
        {"resolution.target_count=4000", "adaptivity.decide_interval=5", "performance.heavy_lanes=8"}},
       {"/scenes/tests/dam_break_small.toml", {"performance.lanes_per_particle=4"}}},
      "performance.team_order=\"forward\"", "performance.team_order=\"last_first\"", 60);
}

// performance.team_groups: the density and force passes take first the particles next to
// a wall ("walls") or with at least N neighbours in the last step ("neighbors"), then the
// others. A schedule only, so the states are the same bit for bit: with either sort
// (their scratch arrays hold the order in different buffers), with the adaptive scene's
// team_order and heavy lanes, and with 4 lanes per particle. A wrong order (a particle
// skipped or done twice) changes the state. In the small dam break every cell is within
// reach of a wall, so "walls" keeps the sorted order there; the paper's column at about
// 30k particles has about half its particles in such cells (bench/warp_model).
TEST(TeamGroups, SameStateBitForBitAsTheSortedOrder) {
  const std::vector<BitCase> cases = {
      {"/scenes/paper/high_res.toml", {"resolution.target_count=30000", "performance.sort=\"counting\""}},
      {"/scenes/tests/dam_break_small.toml", {"performance.sort=\"counting\""}},
      {"/scenes/tests/dam_break_small.toml", {"performance.sort=\"radix\"", "performance.lanes_per_particle=4"}},
      {"/scenes/paper/split_merge.toml", {"resolution.target_count=4000", "adaptivity.decide_interval=5"}},
      {"/scenes/paper/split_merge.toml",
       {"resolution.target_count=4000", "adaptivity.decide_interval=5", "performance.heavy_lanes=8"}}};
  expect_same_bits_with(cases, "performance.team_groups=\"none\"", "performance.team_groups=\"walls\"", 60);
  std::vector<BitCase> by_nbrs = cases;
  for (BitCase& c : by_nbrs) c.sets.push_back("performance.group_min_neighbors=20");
  expect_same_bits_with(by_nbrs, "performance.team_groups=\"none\"", "performance.team_groups=\"neighbors\"", 60);
}

// The grouping's passes alone: flags from neighbour counts read through the permutation,
// their scan, and the order: a permutation of the live particles with the flagged ones
// first, each group ascending; entries past the live count are never flagged. Both forms:
// flags written by GroupFlagPass (the grouping by neighbours) and flags computed where
// the scan and the order pass read them (the walls' form; here from the counts too, with
// the order in an array of its own, so that it does not overwrite the permutation).
TEST(TeamGroups, PassesOrderTheFlaggedFirst) {
  for (const bool stored : {true, false}) {
    SCOPED_TRACE(stored ? "flags stored" : "flags computed where read");
    const int nb = 3000, live = 2700, min_nbrs = 25;
    std::mt19937 rng(7);
    std::vector<uint32_t> perm(nb);
    std::iota(perm.begin(), perm.end(), 0u);
    std::shuffle(perm.begin(), perm.end(), rng);
    std::vector<int> nbrs(nb), flag(nb, -1), ex(nb, -1), order(live, -1);
    for (int& v : nbrs) v = int(rng() % 50);
    int live_dev = live, first = -1;
    GroupFlag f{perm.data(), nbrs.data(), min_nbrs, nullptr, nullptr, BoundaryView{}, &live_dev};
    if (stored) {
      GroupFlagPass fl{f, flag.data()};
      for (int i = 0; i < nb; ++i) fl(i);
      f.flag = flag.data();
    }
    Scanner<CpuExec> scan;
    scan.exclusive_sum_of(f, ex.data(), nb);
    CpuExec::sync();
    GroupOrderPass op{f, ex.data(), &first, order.data()};
    for (int i = 0; i < live; ++i) op(i);
    int want_first = 0;
    for (int i = 0; i < nb; ++i) {
      const bool heavy = i < live && nbrs[perm[i]] >= min_nbrs;
      ASSERT_EQ(f(i), heavy ? 1 : 0) << i;
      if (stored) ASSERT_EQ(flag[i], heavy ? 1 : 0) << i;
      ASSERT_EQ(ex[i], want_first) << i;
      want_first += heavy;
    }
    ASSERT_EQ(first, want_first);
    ASSERT_GT(first, 0);
    ASSERT_LT(first, live);
    std::vector<char> seen(live, 0);
    for (int t = 0; t < live; ++t) {
      ASSERT_GE(order[t], 0) << t;
      ASSERT_LT(order[t], live) << t;
      ASSERT_FALSE(seen[order[t]]) << "particle " << order[t] << " twice";
      seen[order[t]] = 1;
      EXPECT_EQ(f(order[t]), t < first ? 1 : 0) << t;
      if (t > 0 && t != first) EXPECT_LT(order[t - 1], order[t]) << t;
    }
  }
}

// The counting sort's passes alone, against std::stable_sort of (key, index): random
// keys over few cells (crowded ones among them), removed entries (the invalid key) and
// entries past the total. The live region, its keys and the offsets are the stable
// sort's; the whole output is a permutation; the removed entries follow the live ones.
TEST(CountingSort, PassesGiveTheStableSortOrder) {
  for (int trial = 0; trial < 4; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const uint32_t nkeys = trial == 0 ? 3u : 50u + 400u * uint32_t(trial);
    const uint32_t invalid = nkeys;
    const int nb = 5000 + 1000 * trial, total = nb - 300 * trial;
    uint64_t rng = 0x9e3779b97f4a7c15ull * uint64_t(trial + 1);
    auto next = [&] { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return rng; };
    std::vector<uint32_t> key(nb), rank(nb), placed(nb), keys_out(nb), perm(nb);
    std::vector<int> off(nkeys + 1, 0);
    int live = 0;
    for (int i = 0; i < nb; ++i) {
      const bool removed = i >= total || next() % 10 == 0;
      key[i] = removed ? invalid : uint32_t(next() % uint64_t(nkeys));
      live += removed ? 0 : 1;
    }
    // The keys pass's counting, in a shuffled thread order (the GPU's atomics are unordered).
    std::vector<int> order(total);
    for (int i = 0; i < total; ++i) order[i] = i;
    for (int i = total - 1; i > 0; --i) std::swap(order[i], order[next() % uint64_t(i + 1)]);
    for (int i : order) rank[i] = uint32_t(off[key[i]]++);
    int acc = 0;
    for (uint32_t k = 0; k <= nkeys; ++k) {
      const int c = off[k];
      off[k] = acc;
      acc += c;
    }
    ASSERT_EQ(off[nkeys], live);
    const CountingPlacePass place{key.data(), rank.data(), off.data(), &total, placed.data()};
    for (int i = nb - 1; i >= 0; --i) place(i);
    const CountingStablePass stable{key.data(), placed.data(), off.data(), &total, invalid, keys_out.data(), perm.data()};
    for (int q = 0; q < nb; ++q) stable(q);
    std::vector<uint32_t> ref(nb);
    for (int i = 0; i < nb; ++i) ref[i] = uint32_t(i);
    std::stable_sort(ref.begin(), ref.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
    for (int q = 0; q < live; ++q) {
      ASSERT_EQ(perm[q], ref[q]) << "slot " << q;
      ASSERT_EQ(keys_out[q], key[ref[q]]) << "slot " << q;
    }
    for (int q = live; q < nb; ++q) {
      ASSERT_EQ(keys_out[q], invalid) << "slot " << q;
      ASSERT_EQ(key[perm[q]], invalid) << "slot " << q;
    }
    std::vector<uint32_t> sorted = perm;
    std::sort(sorted.begin(), sorted.end());
    for (int i = 0; i < nb; ++i) ASSERT_EQ(sorted[i], uint32_t(i));
  }
}

// The keys pass's ranks (performance.sort = "counting") feeding the placement, with the
// threads arriving in a shuffled order as on the GPU: two grids in one key space, removed
// particles (delete state, Lambda 0) counted in the extra slot, entries past the total
// without a rank. The result is the stable sort of the keys the grids give, the live
// count is the scan's last offset, and every removed particle lands past it.
TEST(CountingSort, KeysRanksFeedThePlacement) {
  GridGeom g0, g1;
  g0.origin = Vec3{0.f, 0.f, 0.f};
  g0.cell = 1.f;
  g0.inv_cell = 1.f;
  g0.nx = g0.ny = g0.nz = 4;
  g1 = g0;
  g1.cell = 0.5f;
  g1.inv_cell = 2.f;
  g1.nx = g1.ny = g1.nz = 8;
  g1.key_offset = g0.ncells();
  const uint32_t nkeys = g0.ncells() + g1.ncells(), invalid = nkeys;
  const int nb = 3000, total = 2600;
  uint64_t rng = 12345;
  auto next = [&] { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return rng; };
  auto unit = [&] { return float(next() % 100000) / 100000.f; };
  std::vector<Vec3> pos(nb);
  std::vector<int8_t> level(nb), state(nb, kStateDefault);
  std::vector<float> blend(nb, 1.f);
  int removed = 0;
  for (int i = 0; i < nb; ++i) {
    pos[i] = Vec3{4.f * unit(), 4.f * unit(), 4.f * unit()};
    level[i] = int8_t(next() % 3 == 0 ? 1 : 0);
    if (next() % 8 == 0) {
      state[i] = kStateDelete;
      blend[i] = next() % 2 ? 0.f : 0.5f;  // removed only at Lambda 0
      if (blend[i] == 0.f && i < total) ++removed;
    }
  }
  std::vector<uint32_t> keys(nb), ranks(nb), placed(nb), keys_out(nb), perm(nb);
  std::vector<int> off(nkeys + 1, 0);
  const KeysPass kp{pos.data(), level.data(), state.data(), blend.data(), keys.data(), ranks.data(), {g0, g1},
                    &total, invalid, off.data(), nullptr, 1, true};
  std::vector<int> order(nb);
  for (int i = 0; i < nb; ++i) order[i] = i;
  for (int i = nb - 1; i > 0; --i) std::swap(order[i], order[next() % uint64_t(i + 1)]);
  for (int i : order) kp(i);
  EXPECT_EQ(off[invalid], removed);  // the removed particles' own slot
  for (int i = total; i < nb; ++i) ASSERT_EQ(ranks[i], 0u);
  int acc = 0;
  for (uint32_t k = 0; k <= nkeys; ++k) {
    const int c = off[k];
    off[k] = acc;
    acc += c;
  }
  const int live = off[invalid];
  EXPECT_EQ(live, total - removed);
  const CountingPlacePass place{keys.data(), ranks.data(), off.data(), &total, placed.data()};
  for (int i : order) place(i);
  const CountingStablePass stable{keys.data(), placed.data(), off.data(), &total, invalid, keys_out.data(), perm.data()};
  for (int q : order) stable(q);
  // The reference: keys straight from the grids, stably sorted.
  std::vector<uint32_t> ref_key(nb, invalid), ref(nb);
  for (int i = 0; i < total; ++i)
    if (!is_removed(state[i], blend[i])) ref_key[i] = (level[i] ? g1 : g0).key_of(pos[i]);
  for (int i = 0; i < nb; ++i) ref[i] = uint32_t(i);
  std::stable_sort(ref.begin(), ref.end(), [&](uint32_t a, uint32_t b) { return ref_key[a] < ref_key[b]; });
  for (int q = 0; q < live; ++q) {
    ASSERT_EQ(perm[q], ref[q]) << "slot " << q;
    ASSERT_EQ(keys_out[q], ref_key[ref[q]]) << "slot " << q;
  }
  for (int q = live; q < nb; ++q) {
    ASSERT_EQ(keys_out[q], invalid) << "slot " << q;
    ASSERT_EQ(ref_key[perm[q]], invalid) << "slot " << q;
  }
  for (int q = total; q < nb; ++q) ASSERT_EQ(perm[q], uint32_t(q));  // past the total: in place
}

// performance.heavy_lanes: the coarse particles next to fine ones go to a launch of their
// own. With one lane there too, every particle is summed exactly as in one launch, so the
// run is the same bit for bit (no particle skipped or computed twice); with two lanes only
// the order of those particles' sums changes: the state differs (the listed particles
// exist), the densities after the first step agree to rounding, and the counts per level
// stay close after 60 steps. Also with the "gather" densities, where fine particles next
// to coarse ones are listed too.
TEST(HeavyLanes, SameStateWithOneLaneAndRoundingWithTwo) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const bool gather : {false, true}) {
    SCOPED_TRACE(gather ? "gather" : "symmetric");
    SceneConfig base = load_small(kSingleAndAdaptive[1]);
    if (gather) base = load_scene(scene_path(kSingleAndAdaptive[1]),
                                  {"resolution.target_count=4000", "adaptivity.decide_interval=1",
                                   "strategies.split.type=surface_only", "physics.density_kernel=\"cubic_spline\"",
                                   "physics.mixed_kernel=\"gather\""});
    base.lanes_per_particle = 1;
    base.adaptivity.decide_interval = 5;  // fused forces and integration between decisions
    auto run = [&](int heavy, int steps, WorldStats* st) {
      SceneConfig s = base;
      s.heavy_lanes = heavy;
      auto w = World::create(s, Backend::Cpu);
      for (int k = 0; k < steps; ++k) w->step();
      if (st) *st = w->stats();
      return w->snapshot();
    };
    WorldStats s0, s1, s2;
    FrameSnapshot a = run(0, 60, &s0), b = run(1, 60, &s1);
    EXPECT_GT(s0.per_level[1], 0);
    ASSERT_EQ(a.count(), b.count());
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.position, b.position);
    EXPECT_EQ(a.velocity, b.velocity);
    EXPECT_EQ(a.density, b.density);
    // Two lanes for the listed particles: a step after the first splits.
    FrameSnapshot c0 = run(0, 3, nullptr), c2 = run(2, 3, nullptr);
    ASSERT_EQ(c0.count(), c2.count());
    ASSERT_EQ(c0.id, c2.id);
    EXPECT_NE(c0.density, c2.density);  // the listed particles were summed by two lanes
    for (size_t i = 0; i < c0.count(); ++i)
      ASSERT_NEAR(c0.density[i], c2.density[i], 1e-4 * base.rho0) << "particle id " << c0.id[i];
    run(2, 60, &s2);
    EXPECT_NEAR(double(s2.per_level[1]), double(s0.per_level[1]), 0.05 * s0.per_level[1] + 16);
  }
}

// World::device_bytes() counts the buffers the world holds (core/memory/buffer.h,
// AllocTally), not a formula: the separate acceleration array of the unfused passes is
// exactly 12 bytes per particle of capacity, and a world holds at least its particle
// fields and the cell offsets of its grid.
TEST(DeviceMemory, CountsTheBuffersTheWorldHolds) {
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig s = load_small(kSingleAndAdaptive[0]);
  auto fused = World::create(s, Backend::Cpu);
  s.fuse_integrate = false;
  auto two = World::create(s, Backend::Cpu);
  ASSERT_EQ(fused->capacity(), two->capacity());
  EXPECT_EQ(two->device_bytes() - fused->device_bytes(), 12 * fused->capacity());
  // pos, vel (12 + 12), mass, h, density, pressure, blend (5 x 4), id (8), level, state
  EXPECT_GT(fused->device_bytes(), (12 + 12 + 5 * 4 + 8 + 2) * fused->capacity());
  const size_t before = fused->device_bytes();
  for (int k = 0; k < 5; ++k) fused->step();
  fused->stats();
  fused->check_guards(GuardLimits{});
  EXPECT_EQ(fused->device_bytes(), before);  // steps, statistics and guards allocate nothing
}

// A single-scale world never splits, merges or decides: it holds none of the fields that
// only serve that (born, surface, energy, decision; 10 bytes per particle); an adaptive
// world holds every one of them.
TEST(DeviceMemory, SingleScaleWorldsHoldNoAdaptivityFields) {
  register_builtin_strategies(StrategyRegistry::global());
  const char* adaptivity_only[] = {"born", "surface", "energy", "decision"};
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    auto w = World::create(load_small(rel), Backend::Cpu);
    std::map<std::string, size_t> parts;
    for (const auto& [name, bytes] : w->device_bytes_by_buffer()) parts[name] += bytes;
    ASSERT_GT(parts["position"], 0u);
    for (const char* f : adaptivity_only) {
      if (adaptive)
        EXPECT_GE(parts[f], w->capacity()) << f;
      else
        EXPECT_EQ(parts[f], 0u) << f;
    }
    for (int k = 0; k < 3; ++k) w->step();  // and steps without them run
    EXPECT_EQ(w->stats().per_level[0] + w->stats().per_level[1], int64_t(w->snapshot().count()));
    // The saved state carries them empty; a state with values for them (a checkpoint
    // written before they were left out) restores, the values ignored, and the resumed
    // world steps bit for bit like the one it was saved from.
    WorldState st = w->save_state();
    int held = 0;
    for (StateArray& a : st.fields)
      for (const char* f : adaptivity_only)
        if (a.name == f) {
          ++held;
          EXPECT_EQ(a.count(), adaptive ? size_t(st.total) : 0u) << f;
          if (!adaptive) a.bytes.assign(size_t(st.total) * size_t(a.elem_bytes), uint8_t(0x5a));
        }
    EXPECT_EQ(held, 4);
    auto resumed = World::create(load_small(rel), Backend::Cpu);
    resumed->restore_state(st);
    w->step();
    resumed->step();
    FrameSnapshot a = w->snapshot(), b = resumed->snapshot();
    ASSERT_EQ(a.count(), b.count());
    EXPECT_EQ(a.position, b.position);
    EXPECT_EQ(a.velocity, b.velocity);
  }
}

// What a step submits (core/exec/launch_tally.h): a step that makes no split/merge
// decision copies nothing to the host and never synchronises (counts stay on the device,
// issue 3; CUDA graphs need it), and the default single-scale step is nine kinds of work,
// ten submissions: the memset of the cell counts, keys, sort, scan, live counts, the
// reorder (two rounds: a single-scale world holds no adaptivity fields), pack, density
// and the fused forces and integration. A deciding
// step reads the new total once.
TEST(StepLaunches, NoHostRoundTripOnStepsThatDoNotDecide) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    SceneConfig s = load_small(rel);
    if (adaptive) s.adaptivity.decide_interval = 4;
    auto w = World::create(s, Backend::Cpu);
    int decided = 0, fine_steps = 0;
    for (int k = 0; k < 40; ++k) {
      const bool decides = adaptive && w->steps() % 4 == 0;
      std::map<std::string, int> step_tally = launches_of(*w, 1);
      const int host = step_tally["copy to the host (synchronous)"] + step_tally["copy to the device (synchronous)"] +
                       step_tally["device synchronisation"] + step_tally["asynchronous copy to the host"];
      if (decides) {
        ++decided;
        EXPECT_EQ(step_tally["copy to the host (synchronous)"], 1) << "step " << k;
        EXPECT_EQ(host, 1) << "step " << k;
        EXPECT_EQ(step_tally["split"], 1);
        EXPECT_EQ(step_tally["merge count"], 1);
      } else {
        EXPECT_EQ(host, 0) << "step " << k << " reads from or waits for the device";
        EXPECT_EQ(step_tally["split"], 0);
      }
      EXPECT_EQ(step_tally["density"], 1);
      EXPECT_EQ(step_tally["radix sort (CUB)"], 1);
      if (!decides && step_tally["forces and integrate"] == 1) ++fine_steps;
      if (!adaptive) {
        int kinds = 0, all = 0;
        for (const auto& [name, c] : step_tally)
          if (c) ++kinds, all += c;
        EXPECT_EQ(kinds, 9);
        EXPECT_EQ(all, 10);  // the reorder moves its fields in two launches
        EXPECT_EQ(step_tally["permute fields"], 2);
      }
    }
    EXPECT_EQ(decided, adaptive ? 10 : 0);
    EXPECT_EQ(fine_steps, adaptive ? 30 : 40);  // every step that does not decide is fused
  }
}

// performance.cuda_graphs on the CPU backend, where CpuExec emulates CUDA graphs (a
// recorded step's launches are closures holding their arguments by value, run when the
// graph is launched; a replayed step's host code runs with launches suppressed). The host
// logic of World::step is the CUDA backend's: keys from the reorder's buffers, the launch
// bound and the lanes; a key's first step direct, its second recorded; decisions direct.
// Steps from graphs must compute what direct steps compute, bit for bit, and submit the
// same work: a single-scale dam break (the reorder's buffers alternate, so two keys), and
// split-and-merge with both blending schemes (splits and merges move the bound).
TEST(CudaGraphs, EmulatedOnTheCpuTheyComputeWhatDirectStepsCompute) {
  register_builtin_strategies(StrategyRegistry::global());
  struct Case {
    const char* rel;
    const char* blending;
  };
  for (Case c : {Case{kSingleAndAdaptive[0], ""}, Case{kSingleAndAdaptive[1], "cfl_simplified"},
                 Case{kSingleAndAdaptive[1], "orthmann_kolb_2012"}}) {
    SCOPED_TRACE(std::string(c.rel) + " " + c.blending);
    const bool adaptive = *c.blending != 0;
    std::vector<std::string> blending;
    if (adaptive) blending = {std::string("strategies.blending={type=\"") + c.blending + "\"}"};
    SceneConfig base = load_small(c.rel, blending);
    base.adaptivity.decide_interval = 5;
    const int steps = 60;
    FrameSnapshot f[2];
    WorldStats st[2];
    std::map<std::string, int> launches[2];
    World::GraphCounts gc[2];
    for (int graphs = 0; graphs < 2; ++graphs) {
      SceneConfig s = base;
      s.cuda_graphs = graphs == 1;
      auto w = World::create(s, Backend::Cpu);
      launches[graphs] = launches_of(*w, steps);
      f[graphs] = w->snapshot();
      st[graphs] = w->stats();
      gc[graphs] = w->graph_counts();
    }
    EXPECT_EQ(gc[0].recorded + gc[0].replayed, 0);
    if (adaptive) {
      EXPECT_GT(st[1].per_level[1], 0);  // splits happened, and blending with them
      // 12 deciding steps run directly; of the other 48, each key's first runs directly.
      EXPECT_GE(gc[1].recorded, 2);
      EXPECT_GT(gc[1].replayed, 24);
      EXPECT_LE(gc[1].recorded * 2 + gc[1].replayed, 48);
    } else {  // two keys (the reorder's buffers alternate): direct, direct, record, record
      EXPECT_EQ(gc[1].recorded, 2);
      EXPECT_EQ(gc[1].replayed, steps - 4);
    }
    EXPECT_EQ(launches[0], launches[1]);  // replayed steps' host code takes the same path
    ASSERT_NO_FATAL_FAILURE(expect_same_state(f[0], f[1]));
    EXPECT_EQ(st[0].per_level[0], st[1].per_level[0]);
    EXPECT_EQ(st[0].per_level[1], st[1].per_level[1]);
  }
}

// Every [performance] option at once, on a small split-and-merge scene with the gather
// densities and Orthmann-Kolb blending: finer search cells, two lanes, heavy lanes, a
// neighbour list with too few slots for some lanes, the counting sort and emulated CUDA
// graphs. The long bit-for-bit tests above check each option alone; this one is short
// enough to run under ASan and UBSan in CI (.ci/run leaves the long ones out there), so
// every option's code runs under the sanitizers. At t = 0 the neighbours are the same and
// the densities agree to rounding; each option took effect (graphs replayed, the list's
// memory, counting placement instead of the radix sort); after 20 steps splits have
// happened in both runs, every value is finite and the counts per level stay close to those of
// the run with the default options.
TEST(PerformanceOptions, AllAtOnceOnASmallAdaptiveScene) {
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig base = load_small(kSingleAndAdaptive[1],
                                {"resolution.target_count=1500", "physics.density_kernel=\"cubic_spline\"",
                                 "physics.mixed_kernel=\"gather\"",
                                 "strategies.blending={type=\"orthmann_kolb_2012\"}"});
  base.adaptivity.decide_interval = 5;
  base.neighbor_list = 0;
  SceneConfig all = base;
  all.cells_per_h = 2;
  all.lanes_per_particle = 2;
  all.heavy_lanes = 4;
  all.neighbor_list = 16;
  all.counting_sort = true;
  all.cuda_graphs = true;
  auto ref = World::create(base, Backend::Cpu);
  auto w = World::create(all, Backend::Cpu);
  // The defaults ("auto") resolved for this backend: the radix sort and no graphs.
  EXPECT_EQ(base.counting_sort, -1);
  EXPECT_EQ(ref->scene().counting_sort, 0);
  EXPECT_EQ(ref->scene().cuda_graphs, 0);
  EXPECT_EQ(w->scene().cuda_graphs, 1);
  FrameSnapshot r0 = ref->snapshot(), a0 = w->snapshot();
  ASSERT_EQ(a0.count(), r0.count());
  std::map<int64_t, size_t> by_id;
  for (size_t i = 0; i < r0.count(); ++i) by_id[r0.id[i]] = i;
  for (size_t i = 0; i < a0.count(); ++i) {
    const size_t j = by_id.at(a0.id[i]);
    ASSERT_EQ(a0.neighbors[i], r0.neighbors[j]) << "particle id " << a0.id[i];
    ASSERT_NEAR(a0.density[i], r0.density[j], 1e-5 * base.rho0) << "particle id " << a0.id[i];
  }
  EXPECT_GE(w->device_bytes(), ref->device_bytes() + size_t(16) * 4 * a0.count());
  const int steps = 20;
  for (int k = 0; k < steps; ++k) ref->step();
  std::map<std::string, int> launches = launches_of(*w, steps);
  EXPECT_EQ(launches["radix sort (CUB)"], 0);
  EXPECT_GT(launches["counting place"], 0);
  EXPECT_GT(w->graph_counts().replayed, 0);
  const WorldStats sa = w->stats(), sr = ref->stats();
  EXPECT_GT(sr.splits, 0);
  EXPECT_GT(sa.splits, 0);
  EXPECT_GT(sa.per_level[1], 0);
  for (int l = 0; l < 2; ++l)
    EXPECT_NEAR(double(sa.per_level[l]), double(sr.per_level[l]), 0.05 * sr.per_level[l] + 16) << "level " << l;
  const FrameSnapshot a1 = w->snapshot();
  for (size_t i = 0; i < a1.count(); ++i) {
    for (int a = 0; a < 3; ++a) {
      ASSERT_TRUE(std::isfinite(a1.position[3 * i + a])) << "particle id " << a1.id[i];
      ASSERT_TRUE(std::isfinite(a1.velocity[3 * i + a])) << "particle id " << a1.id[i];
    }
    ASSERT_TRUE(std::isfinite(a1.density[i])) << "particle id " << a1.id[i];
  }
}

// Recorded steps hold the constants of the step they were recorded on: a live parameter
// change (the embedding API) must not replay old graphs, and a restored state (its own
// counts and launch bound) must step on from there. With graphs emulated on the CPU, a
// run that changes gravity and viscosity after 20 steps, then after 20 more goes back to
// a state saved at step 20, computes what the same run without graphs computes, bit for
// bit; the new gravity took effect.
TEST(CudaGraphs, LiveParameterChangesAndRestoredStatesReachRecordedSteps) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    SceneConfig base = load_small(rel);
    base.adaptivity.decide_interval = 5;
    SceneConfig changed = base;
    changed.gravity = {2.0, -4.0, 0.0};
    changed.viscosity = 2 * base.viscosity + 1e-3;
    FrameSnapshot at[2][2];
    World::GraphCounts gc;
    for (int graphs = 0; graphs < 2; ++graphs) {
      SceneConfig s = base;
      s.cuda_graphs = graphs == 1;
      auto w = World::create(s, Backend::Cpu);
      for (int k = 0; k < 20; ++k) w->step();
      WorldState saved = w->save_state();
      w->apply_live_parameters(changed);
      for (int k = 0; k < 20; ++k) w->step();
      at[graphs][0] = w->snapshot();
      w->restore_state(saved);
      for (int k = 0; k < 20; ++k) w->step();
      at[graphs][1] = w->snapshot();
      if (graphs) gc = w->graph_counts();
    }
    EXPECT_GT(gc.replayed, 20);
    ASSERT_NO_FATAL_FAILURE(expect_same_state(at[0][0], at[1][0]));
    ASSERT_NO_FATAL_FAILURE(expect_same_state(at[0][1], at[1][1]));
    // The sideways gravity moved the fluid in +x on average.
    double mean_vx = 0;
    for (size_t i = 0; i < at[1][0].count(); ++i) mean_vx += at[1][0].velocity[3 * i];
    EXPECT_GT(mean_vx / double(at[1][0].count()), 0.1 * 20 * base.dt);
  }
}

// The emulated graphs themselves: recorded work runs only when the graph is launched, as
// often as it is launched, with the arguments it was recorded with; a replayed step's
// launches do nothing; a host copy or synchronisation inside either is the internal error
// that names performance.cuda_graphs, and leaves the backend launching directly again.
TEST(CudaGraphs, CpuEmulationRecordsArgumentsAndRefusesHostCopies) {
  Buffer<int, CpuExec> a, b;
  a.reserve(8, "a");
  b.reserve(8, "b");
  a.fill_zero(8);
  b.fill_zero(8);
  struct Add {
    int* out;
    int v;
    void operator()(int i) const { out[i] += v + i; }
  };
  int count = 8;  // a launch over a "device" count reads it when it runs
  CpuExec::graph_begin();
  CpuExec::for_each_dev("add", &count, 8, Add{a.data(), 10});
  CpuExec::copy(b.data(), a.data(), 8 * sizeof(int));
  CpuExec::fill_bytes(a.data() + 7, 0, sizeof(int));
  void* g = CpuExec::graph_end();
  EXPECT_EQ(a.data()[3], 0);  // nothing ran while recording
  count = 4;
  CpuExec::graph_launch(g);
  EXPECT_EQ(a.data()[3], 13);
  EXPECT_EQ(a.data()[4], 0);  // the count as it was at the launch
  EXPECT_EQ(b.data()[3], 13);
  CpuExec::graph_launch(g);
  EXPECT_EQ(a.data()[3], 26);
  EXPECT_EQ(b.data()[3], 26);
  CpuExec::set_replaying(true);
  CpuExec::for_each("add", 8, Add{a.data(), 1});  // suppressed: the graph does this work
  CpuExec::set_replaying(false);
  EXPECT_EQ(a.data()[3], 26);
  CpuExec::for_each("add", 8, Add{a.data(), 1});  // direct again
  EXPECT_EQ(a.data()[3], 30);
  CpuExec::graph_destroy(g);

  int h = 0;
  auto expect_internal_error = [&](auto&& what) {
    try {
      what();
      ADD_FAILURE() << "no error";
    } catch (const DeviceError& e) {
      EXPECT_NE(std::string(e.what()).find("performance.cuda_graphs = false"), std::string::npos) << e.what();
    }
    CpuExec::for_each("add", 1, Add{a.data(), 5});  // runs at once: neither recording nor replaying
  };
  const int before = a.data()[0];
  CpuExec::graph_begin();
  expect_internal_error([&] { CpuExec::to_host(&h, a.data(), sizeof(int)); });
  EXPECT_EQ(a.data()[0], before + 5);
  CpuExec::set_replaying(true);
  expect_internal_error([&] { CpuExec::sync(); });
  EXPECT_EQ(a.data()[0], before + 10);
  CpuExec::set_replaying(true);
  expect_internal_error([&] { CpuExec::event_wait(nullptr); });
  EXPECT_EQ(a.data()[0], before + 15);
}

// The allocation tally behind World::device_bytes() (core/memory/buffer.h): a buffer
// joins the tally in scope when it first allocates and keeps it; growth, swaps, moves
// and destruction follow the allocation, and the named parts add up to the total.
TEST(AllocTally, FollowsGrowthSwapsMovesAndDestruction) {
  AllocTally t;
  Buffer<float, CpuExec> outside;
  outside.reserve(7, "outside");  // no tally in scope: not counted
  auto parts_sum = [&] {
    size_t s = 0;
    for (const auto& p : t.parts) s += p.second;
    return s;
  };
  {
    Buffer<float, CpuExec> a, b;
    {
      ScopedAllocTally scope(t);
      a.reserve(10, "a");
      b.reserve(3, "b");
      a.reserve(5, "a");  // no shrink, no change
    }
    EXPECT_EQ(t.bytes, 52u);
    a.reserve(20, "a");  // out of scope, but a belongs to t
    EXPECT_EQ(t.bytes, 92u);
    a.swap(outside);  // the allocations keep their tallies
    EXPECT_EQ(t.bytes, 92u);
    outside.reserve(30, "a");  // now holds a's counted allocation
    EXPECT_EQ(t.bytes, 132u);
    Buffer<float, CpuExec> moved(std::move(b));
    EXPECT_EQ(t.bytes, 132u);
    EXPECT_EQ(parts_sum(), t.bytes);
    ASSERT_EQ(t.parts.size(), 2u);
    EXPECT_EQ(t.parts[0].first, "a");
    EXPECT_EQ(t.parts[0].second, 120u);
    EXPECT_EQ(t.parts[1].second, 12u);
  }
  // a (now the uncounted 7 floats) and moved (b's 12 bytes) are gone
  EXPECT_EQ(t.bytes, 120u);
  EXPECT_EQ(parts_sum(), t.bytes);
}

// World::stats() is reduced on the device (core/sim/stats_pass.h); it must agree with
// the same numbers computed on the host from a snapshot, on a single-scale dam break and
// on a split-and-merge scene with particles in every state.
TEST(WorldStatsReduction, AgreesWithTheHostComputationFromASnapshot) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    const bool adaptive = std::string(rel).find("split") != std::string::npos;
    SceneConfig s = load_small(rel);
    auto w = World::create(s, Backend::Cpu);
    for (int k = 0; k < 40; ++k) w->step();
    w->step();  // the snapshot must see the state stats() sees: no step in between
    WorldStats st = w->stats();
    FrameSnapshot f = w->snapshot();
    ASSERT_EQ(st.count, int64_t(f.count()));
    int64_t lvl[2] = {0, 0}, stt[3] = {0, 0, 0};
    double nb = 0, max_err = 0, max_speed = 0;
    for (size_t i = 0; i < f.count(); ++i) {
      lvl[f.level[i] & 1]++;
      if (adaptive) stt[f.state[i]]++;
      nb += f.neighbors[i];
      max_err = std::max(max_err, (double(f.density[i]) - s.rho0) / s.rho0);
      double v2 = 0;
      for (int a = 0; a < 3; ++a) v2 += double(f.velocity[3 * i + a]) * f.velocity[3 * i + a];
      max_speed = std::max(max_speed, std::sqrt(v2));
    }
    EXPECT_EQ(st.per_level[0], lvl[0]);
    EXPECT_EQ(st.per_level[1], lvl[1]);
    if (adaptive) {
      for (int k = 0; k < 3; ++k) EXPECT_EQ(st.per_state[k], stt[k]) << "state " << k;
      EXPECT_GT(st.per_level[1], 0);
    }
    // Particles appended by the last split have no density yet and are left out of
    // the density and neighbour statistics; with decide_interval 1 there are some.
    const double avg = nb / double(f.count());
    EXPECT_NEAR(st.avg_neighbors, avg, adaptive ? 0.1 * avg : 1e-9 * avg);
    EXPECT_NEAR(st.max_speed, max_speed, 1e-6 * max_speed);
    if (!adaptive) {
      EXPECT_NEAR(st.max_density_error, max_err, 1e-6);
      double sum = 0;
      int64_t nin = 0;
      for (size_t i = 0; i < f.count(); ++i)
        if (f.neighbors[i] >= 0.75 * avg) {
          sum += std::fabs((double(f.density[i]) - s.rho0) / s.rho0);
          ++nin;
        }
      EXPECT_NEAR(st.mean_density_error, sum / double(nin), 1e-6 * sum / double(nin) + 1e-9);
    }
  }
}

// A partial snapshot (World::snapshot(fields), used for probes on frames that are not
// written) holds the same particles in the same order as the full one, with removed
// particles dropped from every array present, and leaves the other arrays empty.
TEST(PartialSnapshot, SameParticlesAsTheFullSnapshot) {
  register_builtin_strategies(StrategyRegistry::global());
  for (const char* rel : kSingleAndAdaptive) {
    SCOPED_TRACE(rel);
    SceneConfig s = load_small(rel);
    auto w = World::create(s, Backend::Cpu);
    for (int k = 0; k < 80; ++k) w->step();
    FrameSnapshot full = w->snapshot();
    FrameSnapshot part = w->snapshot(kSnapPosition | kSnapNeighbors);
    ASSERT_EQ(part.count(), full.count());
    EXPECT_EQ(part.id, full.id);
    EXPECT_EQ(part.position, full.position);
    EXPECT_EQ(part.neighbors, full.neighbors);
    EXPECT_TRUE(part.velocity.empty() && part.density.empty() && part.pressure.empty() && part.mass.empty() &&
                part.h.empty() && part.level.empty() && part.state.empty() && part.blend.empty());
    if (s.adaptivity.enabled) {
      WorldStats st = w->stats();
      EXPECT_GT(st.per_level[1], 0);
      EXPECT_EQ(int64_t(part.count()), st.count) << "removed particles are dropped";
    }
  }
}
