// Built-in strategies on hand-built particle sets (CPU backend): the wavelet turbulence
// energy on uniform and shear flows, the centre-of-mass surface test on a lattice block,
// the split/merge rules of turbulence_energy, surface_only and combined, the blending
// constants, and the registry contract for every registered id (TOML construction,
// unknown keys, valid outputs, no marks on particles that are being blended).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "core/algo/sort_scan.h"
#include "core/base/error.h"
#include "core/config/params.h"
#include "core/exec/cpu_exec.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/registry.h"
#include "strategies/blending/blend_cfl_simplified.h"
#include "strategies/builtin.h"
#include "strategies/split/split_combined.h"
#include "strategies/split/split_surface_only.h"
#include "strategies/split/split_turbulence_energy.h"
#include "strategies/surface/surface_center_of_mass.h"

using namespace sph;

namespace {

constexpr float kRho0 = 1000.f;

// Parameters from TOML text; the root table is the strategy's table.
Params params(const std::string& toml) { return Params(parse_toml(toml, "test.toml"), "", "test.toml"); }

// A particle set on the CPU backend, sorted by cell key like the world does, so that
// the grid ranges index the particle arrays directly. Per-particle tags (block and
// lattice indices) travel with the sort so tests can find particles again.
struct Set {
  float h = 0.02f;  // level-0 support h_L; level 1 has h_L / 2
  std::vector<Vec3> pos, vel;
  std::vector<float> mass, hh, rho, p, blend, energy;
  std::vector<int8_t> level, state, surface, decision;
  std::vector<int64_t> id;
  std::vector<int> born, nbrs;
  struct Tag {
    int block = 0, ix = 0, iy = 0, iz = 0, n = 0;
    bool face() const { return ix == 0 || iy == 0 || iz == 0 || ix == n - 1 || iy == n - 1 || iz == n - 1; }
    bool interior(int k) const { return ix >= k && iy >= k && iz >= k && ix < n - k && iy < n - k && iz < n - k; }
  };
  std::vector<Tag> tag;
  // grid
  GridGeom geom[2];
  std::vector<uint32_t> start, end, bstart{kEmptyCell}, bend{kEmptyCell};
  int live = 0;
  int64_t capacity = 0;
  static constexpr int kSlack = 8;  // entries past the live range that nobody may touch

  void add(Vec3 x, int lv, Vec3 v, Tag t) {
    float dx = lv == 0 ? 0.5f * h : 0.25f * h;  // h = 2 dx on each level
    pos.push_back(x);
    vel.push_back(v);
    mass.push_back(kRho0 * dx * dx * dx);
    hh.push_back(lv == 0 ? h : 0.5f * h);
    rho.push_back(kRho0);
    p.push_back(0.f);
    blend.push_back(1.f);
    energy.push_back(0.f);
    level.push_back(int8_t(lv));
    state.push_back(kStateDefault);
    surface.push_back(0);
    decision.push_back(kDecideNone);
    id.push_back(int64_t(pos.size()) - 1);
    born.push_back(0);
    nbrs.push_back(0);
    tag.push_back(t);
  }
  // n^3 lattice of one level (spacing h_level / 2) with its lower corner at o.
  void add_block(Vec3 o, int n, int lv, int block, const std::function<Vec3(int, int, int)>& v) {
    float dx = lv == 0 ? 0.5f * h : 0.25f * h;
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          add(Vec3{o.x + x * dx, o.y + y * dx, o.z + z * dx}, lv, v(x, y, z), Tag{block, x, y, z, n});
  }

  template <class T>
  static void permute(std::vector<T>& a, const std::vector<uint32_t>& perm, T fill) {
    std::vector<T> b(perm.size() + kSlack, fill);
    for (size_t i = 0; i < perm.size(); ++i) b[i] = a[perm[i]];
    a.swap(b);
  }

  // Sort by cell key (KeysPass, RadixSorter, CellRangesPass as the core does), permute
  // every field, pad kSlack entries past the live range.
  // Garbage in the live entries' outputs, so that a pass that writes nothing shows.
  void poison_outputs() {
    for (int i = 0; i < live; ++i) {
      energy[i] = -7.f;
      decision[i] = 77;
    }
  }
  void build() {
    int n = int(pos.size());
    Vec3 lo = pos[0], hi = pos[0];
    for (const Vec3& x : pos) {
      lo = vmin(lo, x);
      hi = vmax(hi, x);
    }
    Vec3 origin{lo.x - h, lo.y - h, lo.z - h};
    auto cells = [&](float ext, float c) { return int(std::ceil((ext + 2.f * h) / c)) + 1; };
    geom[0] = GridGeom{origin, h, 1.f / h, cells(hi.x - lo.x, h), cells(hi.y - lo.y, h), cells(hi.z - lo.z, h), 0};
    float h1 = 0.5f * h;
    geom[1] = GridGeom{origin, h1, 1.f / h1, 2 * geom[0].nx, 2 * geom[0].ny, 2 * geom[0].nz, geom[0].ncells()};
    uint32_t nkeys = geom[0].ncells() + geom[1].ncells();
    std::vector<uint32_t> keys(n), vals(n), ks(n), vs(n);
    int total = n;
    KeysPass kp{pos.data(), level.data(), state.data(), blend.data(), keys.data(), vals.data(),
                {geom[0], geom[1]}, &total, nkeys};
    CpuExec::for_each("keys", n, kp);
    RadixSorter<CpuExec> sorter;
    sorter.reserve(n);
    sorter.sort_pairs(keys.data(), vals.data(), ks.data(), vs.data(), n, bits_for(nkeys));
    start.assign(nkeys + 1, kEmptyCell);
    end.assign(nkeys + 1, 0);
    live = -1;
    CellRangesPass cr{ks.data(), start.data(), end.data(), n, nkeys, &live};
    CpuExec::for_each("ranges", n, cr);
    ASSERT_EQ(live, n);
    permute(pos, vs, Vec3{});
    permute(vel, vs, Vec3{});
    permute(mass, vs, 0.f);
    permute(hh, vs, 0.f);
    permute(rho, vs, 0.f);
    permute(p, vs, 0.f);
    permute(blend, vs, 0.f);
    permute(energy, vs, -7.f);
    permute(level, vs, int8_t(0));
    permute(state, vs, int8_t(kStateDefault));
    permute(surface, vs, int8_t(9));
    permute(decision, vs, int8_t(9));
    permute(id, vs, int64_t(-1));
    permute(born, vs, 0);
    permute(nbrs, vs, 0);
    permute(tag, vs, Tag{});
    capacity = n + kSlack;
  }

  StrategyContext ctx() {
    StrategyContext c{};
    c.P = ParticleView{pos.data(),   vel.data(),  mass.data(),    hh.data(),     rho.data(),
                       p.data(),     level.data(), state.data(),  blend.data(),  id.data(),
                       born.data(),  surface.data(), energy.data(), nbrs.data()};
    c.decision = decision.data();
    c.grids[0] = GridView{geom[0], start.data(), end.data()};
    c.grids[1] = GridView{geom[1], start.data(), end.data()};
    for (auto& lv : c.bnd.level) {
      lv.grid = GridView{GridGeom{geom[0].origin, h, 1.f / h, 1, 1, 1, 0}, bstart.data(), bend.data()};
      lv.count = 0;
    }
    c.C = SphConsts{};
    c.C.rho0 = kRho0;
    c.C.dt = 1e-4f;
    c.C.level_h[0] = h;
    c.C.level_h[1] = 0.5f * h;
    c.C.num_levels = 2;
    c.live = &live;
    c.capacity = capacity;
    c.step = 0;
    c.time = 0.0;
    c.scene = nullptr;
    return c;
  }

  // The kSlack entries past the live range still hold their fill values.
  void expect_tail_untouched() const {
    for (int64_t i = live; i < capacity; ++i) {
      EXPECT_EQ(decision[i], 9) << i;
      EXPECT_EQ(surface[i], 9) << i;
      EXPECT_EQ(energy[i], -7.f) << i;
    }
  }
};

Vec3 shear(int iy, int n) { return Vec3{iy >= n / 2 ? 1.f : -1.f, 0.f, 0.f}; }

// Two 12^3 blocks, far apart: level 0 (block 0) and level 1 (block 1), both in a shear
// layer v_x = +1 above the middle row (iy >= 6) and -1 below.
Set shear_blocks() {
  Set s;
  const int n = 12;
  s.add_block(Vec3{0.f, 0.f, 0.f}, n, 0, 0, [&](int, int y, int) { return shear(y, n); });
  s.add_block(Vec3{0.2f, 0.f, 0.f}, n, 1, 1, [&](int, int y, int) { return shear(y, n); });
  return s;
}

// A mixed-scale set for the contract tests: a level-0 block touching a level-1 block,
// random velocities, some particles being blended in or out.
Set mixed_set(unsigned seed) {
  Set s;
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, 0.5f);
  auto rv = [&](int, int, int) { return Vec3{g(rng), g(rng), g(rng)}; };
  s.add_block(Vec3{0.f, 0.f, 0.f}, 8, 0, 0, rv);
  s.add_block(Vec3{8 * 0.01f, 0.f, 0.f}, 16, 1, 1, rv);
  std::uniform_int_distribution<int> u(0, 9);
  for (size_t i = 0; i < s.pos.size(); ++i) {
    int k = u(rng);
    if (k == 0) {
      s.state[i] = kStateInsert;
      s.blend[i] = 0.3f;
    } else if (k == 1) {
      s.state[i] = kStateDelete;
      s.blend[i] = 0.7f;
    }
  }
  return s;
}

}  // namespace

// ---------------------------------------------------------------- turbulence energy

TEST(TurbulenceEnergy, MexicanHatHasZeroMeanIn3D) {
  // int_0^inf psi(q) 4 pi q^2 dq = 0 (midpoint rule to q = 12).
  double sum3 = 0.0, sum2 = 0.0, dq = 1e-4;
  for (double q = 0.5 * dq; q < 12.0; q += dq) {
    sum3 += double(mexican_hat3(float(q * q))) * q * q * dq;
    sum2 += (2.0 - q * q) * std::exp(-0.5 * q * q) * q * q * dq;  // the 2-D form
  }
  EXPECT_NEAR(sum3, 0.0, 1e-5);
  EXPECT_LT(sum2, -1.0);  // -sqrt(pi/2): not a wavelet in 3-D
}

TEST(TurbulenceEnergy, UniformFlowGivesExactlyZero) {
  Set s;
  s.add_block(Vec3{0.f, 0.f, 0.f}, 12, 0, 0, [](int, int, int) { return Vec3{0.3f, -0.2f, 0.7f}; });
  s.build();
  s.poison_outputs();
  StrategyContext c = s.ctx();
  TurbulenceEnergy<CpuExec> te(params(""));
  te.decide(c);
  for (int i = 0; i < s.live; ++i) {
    EXPECT_EQ(s.energy[i], 0.f) << i;
    EXPECT_EQ(s.decision[i], kDecideNone) << i;
  }
  s.expect_tail_untouched();
}

TEST(TurbulenceEnergy, UniformFlowOnMixedScalesGivesExactlyZero) {
  Set s = mixed_set(3);
  for (auto& v : s.vel) v = Vec3{-1.5f, 0.25f, 2.f};
  s.build();
  s.poison_outputs();
  StrategyContext c = s.ctx();
  TurbulenceEnergyPass e{c.P, {c.grids[0], c.grids[1]}, c.C, turbulence_inv_scale(c.C, 0.5f)};
  CpuExec::for_each_dev("energy", c.live, c.capacity, e);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.energy[i], 0.f) << i;
  s.expect_tail_untouched();
}

TEST(TurbulenceEnergy, ShearLayerIsEnergeticAndTheRestIsNot) {
  Set s = shear_blocks();
  s.build();
  StrategyContext c = s.ctx();
  TurbulenceEnergy<CpuExec> te(params(""));
  ASSERT_FLOAT_EQ(te.threshold(), 0.02f);
  te.decide(c);
  int near = 0;
  for (int i = 0; i < s.live; ++i) {
    const auto& t = s.tag[i];
    float E = s.energy[i];
    ASSERT_TRUE(std::isfinite(E));
    if (t.iy == 5 || t.iy == 6) {
      EXPECT_GT(E, te.threshold()) << "block " << t.block << " iy " << t.iy;
      ++near;
    }
    if (t.iy <= 3 || t.iy >= 8) {
      EXPECT_EQ(E, 0.f) << "block " << t.block << " iy " << t.iy;
    }
    // |v^| <= max |v_j - v_i| = 2, so E <= 2
    EXPECT_LE(E, 2.f);
  }
  EXPECT_EQ(near, 2 * 2 * 12 * 12);
  s.expect_tail_untouched();
}

TEST(TurbulenceEnergy, SplitsLowResolutionInTheLayerAndMergesQuietHighResolution) {
  Set s = shear_blocks();
  // A few particles in the layer are being blended: never marked.
  int blended = 0;
  for (size_t i = 0; i < s.pos.size(); ++i) {
    if ((s.tag[i].iy == 5 || s.tag[i].iy == 6 || s.tag[i].iy == 0) && s.tag[i].ix == 4) {
      s.state[i] = (i % 2) ? kStateInsert : kStateDelete;
      s.blend[i] = 0.5f;
      ++blended;
    }
  }
  ASSERT_GT(blended, 0);
  s.build();
  StrategyContext c = s.ctx();
  TurbulenceEnergy<CpuExec> te(params("threshold = 0.02\nscale_factor = 0.5\n"));
  te.decide(c);
  int splits = 0, merges = 0;
  for (int i = 0; i < s.live; ++i) {
    const auto& t = s.tag[i];
    int8_t d = s.decision[i];
    if (s.state[i] != kStateDefault) {
      EXPECT_EQ(d, kDecideNone);
      continue;
    }
    if (s.level[i] == 0) {
      EXPECT_NE(d, kDecideMerge);
      EXPECT_EQ(d == kDecideSplit, s.energy[i] > 0.02f);
      if (t.iy == 5 || t.iy == 6) {
        EXPECT_EQ(d, kDecideSplit) << "iy " << t.iy;
      }
      if (t.iy <= 3 || t.iy >= 8) {
        EXPECT_EQ(d, kDecideNone) << "iy " << t.iy;
      }
      splits += d == kDecideSplit;
    } else {
      EXPECT_NE(d, kDecideSplit);
      EXPECT_EQ(d == kDecideMerge, s.energy[i] < 0.02f);
      if (t.iy == 5 || t.iy == 6) {
        EXPECT_EQ(d, kDecideNone) << "iy " << t.iy;
      }
      if (t.iy <= 3 || t.iy >= 8) {
        EXPECT_EQ(d, kDecideMerge) << "iy " << t.iy;
      }
      merges += d == kDecideMerge;
    }
  }
  EXPECT_GT(splits, 0);
  EXPECT_GT(merges, 0);
  s.expect_tail_untouched();
}

TEST(TurbulenceEnergy, ThresholdAndScaleAreUsed) {
  Set s = shear_blocks();
  s.build();
  StrategyContext c = s.ctx();
  TurbulenceEnergy<CpuExec> big(params("threshold = 1000.0\n"));
  big.decide(c);
  for (int i = 0; i < s.live; ++i) {
    if (s.level[i] == 0) {
      EXPECT_EQ(s.decision[i], kDecideNone);
    }
    if (s.level[i] == 1) {
      EXPECT_EQ(s.decision[i], kDecideMerge);
    }
  }
  // The scale changes the weights (the cut-off stays r < max(h_i, h_j)).
  TurbulenceEnergy<CpuExec> narrow(params(""));
  narrow.decide(c);
  std::vector<float> e_narrow(s.energy.begin(), s.energy.begin() + s.live);
  TurbulenceEnergy<CpuExec> wide(params("scale_factor = 2.0\n"));
  wide.decide(c);
  int differ = 0;
  for (int i = 0; i < s.live; ++i) {
    if (s.tag[i].iy == 5 || s.tag[i].iy == 6) {
      EXPECT_GT(s.energy[i], 0.f);
      differ += s.energy[i] != e_narrow[i];
    }
    if (s.tag[i].iy <= 3 || s.tag[i].iy >= 8) {
      EXPECT_EQ(s.energy[i], 0.f);
    }
  }
  EXPECT_GT(differ, 0);
}

TEST(TurbulenceEnergy, ParametersAreRangeChecked) {
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("threshold = 0.0\n")), ConfigError);
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("threshold = -1.0\n")), ConfigError);
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("threshold = 2e6\n")), ConfigError);
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("threshold = \"high\"\n")), ConfigError);
  // The paper's E^theta = 300 as a preset: the threshold at which split_only splits as
  // many particles as the paper's did (kPaperEnergyThreshold, bench/RESULTS.md).
  EXPECT_FLOAT_EQ(TurbulenceEnergy<CpuExec>(params("threshold = \"paper\"\n")).threshold(), 1.0f);
  EXPECT_FLOAT_EQ(CombinedSplit<CpuExec>(params("threshold = \"paper\"\n")).threshold(), 1.0f);
  try {
    TurbulenceEnergy<CpuExec> bad(params("threshold = \"papre\"\n"));
    ADD_FAILURE() << "a misspelt preset was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("nor \"paper\""), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("carried over as 1 J/kg"), std::string::npos) << e.what();
  }
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("scale_factor = 0.05\n")), ConfigError);
  EXPECT_THROW(TurbulenceEnergy<CpuExec>(params("scale_factor = 2.5\n")), ConfigError);
  EXPECT_NO_THROW(TurbulenceEnergy<CpuExec>(params("scale_factor = 2.0\nthreshold = 5\n")));
  EXPECT_THROW(CombinedSplit<CpuExec>(params("threshold = 0.0\n")), ConfigError);
  EXPECT_THROW(CombinedSplit<CpuExec>(params("scale_factor = 0.01\n")), ConfigError);
  TurbulenceEnergy<CpuExec> d(params(""));
  EXPECT_FLOAT_EQ(d.threshold(), 0.02f);
  EXPECT_FLOAT_EQ(d.scale_factor(), 0.5f);
  EXPECT_FALSE(d.needs_surface());
}

// ---------------------------------------------------------------- centre of mass

TEST(CenterOfMass, LatticeFacesAreSurfaceAndInteriorIsNot) {
  for (int lv = 0; lv < 2; ++lv) {
    Set s;
    s.add_block(Vec3{0.f, 0.f, 0.f}, 12, lv, 0, [](int, int, int) { return Vec3{}; });
    s.build();
    StrategyContext c = s.ctx();
    CenterOfMass<CpuExec> det(params(""));
    det.detect(c);
    int faces = 0, inner = 0;
    for (int i = 0; i < s.live; ++i) {
      const auto& t = s.tag[i];
      if (t.face()) {
        EXPECT_EQ(s.surface[i], 1) << "level " << lv << " " << t.ix << "," << t.iy << "," << t.iz;
        ++faces;
      } else if (t.interior(2)) {
        EXPECT_EQ(s.surface[i], 0) << "level " << lv << " " << t.ix << "," << t.iy << "," << t.iz;
        ++inner;
      }
      EXPECT_TRUE(s.surface[i] == 0 || s.surface[i] == 1);
    }
    EXPECT_EQ(faces, 12 * 12 * 12 - 10 * 10 * 10);
    EXPECT_EQ(inner, 8 * 8 * 8);
    s.expect_tail_untouched();
  }
}

TEST(CenterOfMass, ParametersAreUsedAndRangeChecked) {
  // threshold close to 1 and no neighbour minimum: even corners (offset ~0.36 h) pass.
  Set s;
  s.add_block(Vec3{0.f, 0.f, 0.f}, 6, 0, 0, [](int, int, int) { return Vec3{}; });
  s.build();
  StrategyContext c = s.ctx();
  CenterOfMass<CpuExec> lax(params("threshold = 0.99\nmin_neighbors = 0\n"));
  lax.detect(c);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.surface[i], 0);
  // Neighbour minimum above the interior count (26 at h = 2 dx, up to 32 when the six
  // lattice points at exactly r = h round inside): everything is surface.
  CenterOfMass<CpuExec> crowd(params("threshold = 0.99\nmin_neighbors = 40\n"));
  crowd.detect(c);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.surface[i], 1);

  EXPECT_THROW(CenterOfMass<CpuExec>(params("threshold = 0.0\n")), ConfigError);
  EXPECT_THROW(CenterOfMass<CpuExec>(params("threshold = 1.0\n")), ConfigError);
  EXPECT_THROW(CenterOfMass<CpuExec>(params("min_neighbors = -1\n")), ConfigError);
  EXPECT_THROW(CenterOfMass<CpuExec>(params("min_neighbors = 201\n")), ConfigError);
  EXPECT_THROW(CenterOfMass<CpuExec>(params("min_neighbors = 2.5\n")), ConfigError);
  CenterOfMass<CpuExec> d(params(""));
  EXPECT_FLOAT_EQ(d.threshold(), 0.1f);
  EXPECT_EQ(d.min_neighbors(), 10);
}

TEST(CenterOfMass, IsolatedParticlesAreSurface) {
  Set s;
  s.add(Vec3{0.f, 0.f, 0.f}, 0, Vec3{}, {});
  s.add(Vec3{0.1f, 0.f, 0.f}, 1, Vec3{}, {});
  s.add(Vec3{0.105f, 0.f, 0.f}, 1, Vec3{}, {});  // one neighbour, symmetric pair
  s.build();
  StrategyContext c = s.ctx();
  CenterOfMass<CpuExec> det(params(""));
  det.detect(c);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.surface[i], 1);
}

// ---------------------------------------------------------------- surface_only, combined

TEST(SurfaceOnly, FollowsTheSurfaceFlag) {
  Set s = mixed_set(5);
  for (size_t i = 0; i < s.pos.size(); ++i) s.surface[i] = int8_t(i % 3 == 0);
  s.build();
  s.poison_outputs();
  StrategyContext c = s.ctx();
  SurfaceOnly<CpuExec> so(params(""));
  EXPECT_TRUE(so.needs_surface());
  so.decide(c);
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < s.live; ++i) {
    int8_t want = kDecideNone;
    if (s.state[i] == kStateDefault) {
      if (s.level[i] == 0 && s.surface[i]) want = kDecideSplit;
      if (s.level[i] == 1 && !s.surface[i]) want = kDecideMerge;
    }
    EXPECT_EQ(s.decision[i], want) << i;
    EXPECT_EQ(s.energy[i], 0.f);
    ++counts[s.decision[i]];
  }
  EXPECT_GT(counts[0], 0);
  EXPECT_GT(counts[1], 0);
  EXPECT_GT(counts[2], 0);
  s.expect_tail_untouched();
}

TEST(Combined, SurfaceAndEnergyTogether) {
  Set s = shear_blocks();
  // Surface flags in stripes along x, so that every row of the shear has both.
  for (size_t i = 0; i < s.pos.size(); ++i) s.surface[i] = int8_t(s.tag[i].ix % 2);
  for (size_t i = 0; i < s.pos.size(); ++i)
    if (s.tag[i].iz == 3) {
      s.state[i] = kStateInsert;
      s.blend[i] = 0.2f;
    }
  s.build();
  StrategyContext c = s.ctx();
  CombinedSplit<CpuExec> cb(params(""));
  EXPECT_TRUE(cb.needs_surface());
  EXPECT_FLOAT_EQ(cb.threshold(), 0.02f);
  EXPECT_FLOAT_EQ(cb.scale_factor(), 0.5f);
  cb.decide(c);
  std::vector<float> e_comb(s.energy.begin(), s.energy.begin() + s.live);
  std::vector<int8_t> d_comb(s.decision.begin(), s.decision.begin() + s.live);
  // Same energy as turbulence_energy with the same parameters.
  TurbulenceEnergy<CpuExec> te(params(""));
  te.decide(c);
  int splits = 0, merges = 0, kept_surface = 0;
  for (int i = 0; i < s.live; ++i) {
    EXPECT_EQ(e_comb[i], s.energy[i]) << i;
    const float E = e_comb[i];
    const bool surf = s.surface[i] != 0;
    int8_t want = kDecideNone;
    if (s.state[i] == kStateDefault) {
      if (s.level[i] == 0 && surf && E > 0.02f) want = kDecideSplit;
      if (s.level[i] == 1 && (!surf || E < 0.02f)) want = kDecideMerge;
    }
    EXPECT_EQ(d_comb[i], want) << i;
    splits += d_comb[i] == kDecideSplit;
    merges += d_comb[i] == kDecideMerge;
    // high-resolution surface particles in the layer stay
    if (s.level[i] == 1 && surf && s.state[i] == kStateDefault && (s.tag[i].iy == 5 || s.tag[i].iy == 6)) {
      EXPECT_EQ(d_comb[i], kDecideNone);
      ++kept_surface;
    }
    // low-resolution interior particles in the layer do not split
    if (s.level[i] == 0 && !surf) {
      EXPECT_EQ(d_comb[i], kDecideNone);
    }
  }
  EXPECT_GT(splits, 0);
  EXPECT_GT(merges, 0);
  EXPECT_GT(kept_surface, 0);
}

// ---------------------------------------------------------------- blending

TEST(CflSimplified, SetsVelocityLimitAndKeepsOrOverridesBlendIncrement) {
  SphConsts C{};
  float dl = 0.02f;
  CflSimplified<CpuExec> def(params(""));
  def.configure(C, dl);
  EXPECT_FLOAT_EQ(dl, 0.02f);
  EXPECT_FLOAT_EQ(C.vel_alpha, 0.5f);
  CflSimplified<CpuExec> own(params("delta_lambda = 0.1\nalpha = 0.25\n"));
  own.configure(C, dl);
  EXPECT_FLOAT_EQ(dl, 0.1f);
  EXPECT_FLOAT_EQ(C.vel_alpha, 0.25f);
  EXPECT_NO_THROW(CflSimplified<CpuExec>(params("delta_lambda = 1.0\nalpha = 1.0\n")));
  EXPECT_THROW(CflSimplified<CpuExec>(params("delta_lambda = 0.0\n")), ConfigError);
  EXPECT_THROW(CflSimplified<CpuExec>(params("delta_lambda = 1.5\n")), ConfigError);
  EXPECT_THROW(CflSimplified<CpuExec>(params("alpha = 0.0\n")), ConfigError);
  EXPECT_THROW(CflSimplified<CpuExec>(params("alpha = 1.01\n")), ConfigError);
}

// ---------------------------------------------------------------- registry contract

namespace {

const StrategyKind kKinds[] = {StrategyKind::Surface, StrategyKind::Split, StrategyKind::Blending};

std::string strategy_toml(StrategyKind k, const std::string& id, const std::string& extra = "") {
  return std::string("[strategies.") + strategy_kind_name(k) + "]\ntype = \"" + id + "\"\n" + extra;
}

struct Built {
  std::unique_ptr<SurfaceDetector> surface;
  std::unique_ptr<SplitCriterion> split;
  std::unique_ptr<BlendingScheme> blending;
};

Built make(StrategyKind k, const Params& t) {
  const StrategyRegistry& r = StrategyRegistry::global();
  Built b;
  if (k == StrategyKind::Surface) b.surface = r.make_surface(t, Backend::Cpu);
  if (k == StrategyKind::Split) b.split = r.make_split(t, Backend::Cpu);
  if (k == StrategyKind::Blending) b.blending = r.make_blending(t, Backend::Cpu);
  return b;
}

}  // namespace

TEST(StrategyContract, BuiltinsAreRegisteredIdempotently) {
  register_builtin_strategies(StrategyRegistry::global());
  EXPECT_NO_THROW(register_builtin_strategies(StrategyRegistry::global()));
  StrategyRegistry local;
  register_builtin_strategies(local);
  EXPECT_NO_THROW(register_builtin_strategies(local));
  EXPECT_EQ(local.ids(StrategyKind::Surface), std::vector<std::string>({"center_of_mass"}));
  EXPECT_EQ(local.ids(StrategyKind::Split),
            std::vector<std::string>({"combined", "surface_only", "turbulence_energy"}));
  EXPECT_EQ(local.ids(StrategyKind::Blending), std::vector<std::string>({"cfl_simplified", "orthmann_kolb_2012"}));
  for (StrategyKind k : kKinds)
    for (const auto& id : local.ids(k)) EXPECT_TRUE(local.has(k, id, Backend::Cpu)) << id;
}

TEST(StrategyContract, EveryIdBuildsFromTomlAndRejectsUnknownKeys) {
  register_builtin_strategies(StrategyRegistry::global());
  for (StrategyKind k : kKinds) {
    auto ids = StrategyRegistry::global().ids(k);
    ASSERT_FALSE(ids.empty());
    for (const auto& id : ids) {
      SCOPED_TRACE(std::string(strategy_kind_name(k)) + " " + id);
      {
        Params root(parse_toml(strategy_toml(k, id), "test.toml"), "", "test.toml");
        Params t = root.table("strategies").table(strategy_kind_name(k));
        Built b = make(k, t);
        ASSERT_TRUE(b.surface || b.split || b.blending);
        const char* got = b.surface ? b.surface->id() : b.split ? b.split->id() : b.blending->id();
        EXPECT_EQ(std::string(got), id);
        EXPECT_NO_THROW(root.finish());
      }
      {
        Params root(parse_toml(strategy_toml(k, id, "no_such_parameter = 1\n"), "test.toml"), "", "test.toml");
        Params t = root.table("strategies").table(strategy_kind_name(k));
        Built b = make(k, t);
        try {
          t.finish();
          ADD_FAILURE() << "unknown key not reported";
        } catch (const ConfigError& e) {
          EXPECT_NE(std::string(e.what()).find("no_such_parameter"), std::string::npos) << e.what();
        }
      }
    }
  }
}

TEST(StrategyContract, EveryIdWritesOnlyValidValues) {
  register_builtin_strategies(StrategyRegistry::global());
  const StrategyRegistry& r = StrategyRegistry::global();
  auto run_on = [&](StrategyKind k, const std::string& id, Set& s) {
    SCOPED_TRACE(std::string(strategy_kind_name(k)) + " " + id);
    Params root(parse_toml(strategy_toml(k, id), "test.toml"), "", "test.toml");
    Params t = root.table("strategies").table(strategy_kind_name(k));
    s.build();
    const std::vector<Vec3> pos0 = s.pos, vel0 = s.vel;
    const std::vector<float> blend0 = s.blend, rho0 = s.rho, mass0 = s.mass;
    const std::vector<int8_t> state0 = s.state, level0 = s.level;
    s.poison_outputs();
    StrategyContext c = s.ctx();
    if (k == StrategyKind::Surface) {
      for (int i = 0; i < s.live; ++i) s.surface[i] = 5;
      r.make_surface(t, Backend::Cpu)->detect(c);
      for (int i = 0; i < s.live; ++i) ASSERT_TRUE(s.surface[i] == 0 || s.surface[i] == 1) << i;
    } else if (k == StrategyKind::Split) {
      for (int i = 0; i < s.live; ++i) s.surface[i] = int8_t(i % 2);
      auto sc = r.make_split(t, Backend::Cpu);
      if (sc->needs_surface()) r.make_surface(params("type = \"center_of_mass\"\n"), Backend::Cpu)->detect(c);
      sc->decide(c);
      for (int i = 0; i < s.live; ++i) {
        ASSERT_TRUE(s.decision[i] >= 0 && s.decision[i] <= 2) << i << ": " << int(s.decision[i]);
        ASSERT_TRUE(std::isfinite(s.energy[i]) && s.energy[i] >= 0.f) << i << ": " << s.energy[i];
        if (s.state[i] != kStateDefault) {
          ASSERT_EQ(s.decision[i], kDecideNone) << i;
        }
        if (s.decision[i] == kDecideSplit) {
          ASSERT_EQ(s.level[i], 0) << i;
        }
        if (s.decision[i] == kDecideMerge) {
          ASSERT_EQ(s.level[i], 1) << i;
        }
      }
    } else {
      auto b = r.make_blending(t, Backend::Cpu);
      SphConsts C = c.C;
      float dl = 0.02f;
      b->configure(C, dl);
      EXPECT_TRUE(dl > 0.f && dl <= 1.f);
      EXPECT_TRUE(C.vel_alpha >= 0.f && std::isfinite(C.vel_alpha));
      b->on_step(c);
    }
    // inputs untouched
    EXPECT_EQ(state0, s.state);
    EXPECT_EQ(level0, s.level);
    EXPECT_EQ(blend0, s.blend);
    EXPECT_EQ(rho0, s.rho);
    EXPECT_EQ(mass0, s.mass);
    for (int i = 0; i < s.live; ++i) {
      ASSERT_EQ(pos0[i].x, s.pos[i].x);
      ASSERT_EQ(vel0[i].y, s.vel[i].y);
    }
    for (int64_t i = s.live; i < s.capacity; ++i) ASSERT_EQ(s.decision[i], 9) << "past live: " << i;
  };
  for (StrategyKind k : kKinds)
    for (const auto& id : r.ids(k)) {
      Set mixed = mixed_set(11);
      run_on(k, id, mixed);
      Set sh = shear_blocks();
      for (size_t i = 0; i < sh.pos.size(); ++i)
        if (i % 7 == 0) {
          sh.state[i] = (i % 2) ? kStateInsert : kStateDelete;
          sh.blend[i] = 0.5f;
        }
      run_on(k, id, sh);
    }
}

// A [strategies.X] table without `type` tunes the default strategy of its kind (what
// World passes as default_id): `--set strategies.split.threshold=5` on a scene without
// that table. Without a default, `type` is required and the message lists the ids.
TEST(StrategyContract, ATableWithoutTypeIsTheDefaultOrListsTheIds) {
  register_builtin_strategies(StrategyRegistry::global());
  const StrategyRegistry& r = StrategyRegistry::global();
  Params root(parse_toml("[strategies.blending]\nalpha = 0.25\n[strategies.split]\nthreshold = 5.0\n"
                         "[strategies.surface]\nmin_neighbors = 7\n",
                         "test.toml"),
              "", "test.toml");
  Params st = root.table("strategies");
  auto b = r.make_blending(st.table("blending"), Backend::Cpu, "cfl_simplified");
  EXPECT_STREQ(b->id(), "cfl_simplified");
  ASSERT_NE(dynamic_cast<CflSimplified<CpuExec>*>(b.get()), nullptr);
  EXPECT_FLOAT_EQ(dynamic_cast<CflSimplified<CpuExec>*>(b.get())->alpha(), 0.25f);
  EXPECT_STREQ(r.make_split(st.table("split"), Backend::Cpu, "combined")->id(), "combined");
  EXPECT_STREQ(r.make_surface(st.table("surface"), Backend::Cpu, "center_of_mass")->id(), "center_of_mass");
  EXPECT_NO_THROW(root.finish());  // every key was read by the default strategies
  for (StrategyKind k : kKinds) {
    try {
      make(k, st.table(strategy_kind_name(k)));
      ADD_FAILURE() << "no error for a " << strategy_kind_name(k) << " table without type or default";
    } catch (const ConfigError& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find("strategies." + std::string(strategy_kind_name(k)) + ".type"), std::string::npos) << msg;
      for (const auto& id : r.ids(k)) EXPECT_NE(msg.find(id), std::string::npos) << msg;
    }
  }
}

TEST(StrategyContract, UnknownIdListsTheAvailableOnes) {
  register_builtin_strategies(StrategyRegistry::global());
  const StrategyRegistry& r = StrategyRegistry::global();
  for (StrategyKind k : kKinds) {
    Params root(parse_toml(strategy_toml(k, "no_such_strategy"), "test.toml"), "", "test.toml");
    Params t = root.table("strategies").table(strategy_kind_name(k));
    try {
      make(k, t);
      ADD_FAILURE() << "no error for an unknown " << strategy_kind_name(k) << " id";
    } catch (const ConfigError& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find("no_such_strategy"), std::string::npos) << msg;
      for (const auto& id : r.ids(k)) EXPECT_NE(msg.find(id), std::string::npos) << msg;
    }
  }
  // a near miss gets a suggestion
  Params root(parse_toml(strategy_toml(StrategyKind::Split, "turbulence_enrgy"), "test.toml"), "", "test.toml");
  try {
    make(StrategyKind::Split, root.table("strategies").table("split"));
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'turbulence_energy'"), std::string::npos) << e.what();
  }
}
