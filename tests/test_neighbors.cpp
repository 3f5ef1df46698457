// Uniform-grid neighbour search (keys, CUB/std sort, Green 2008 cell ranges) against
// brute force, on random and clustered sets, with points on cell borders and outside
// the grid, and for the two-scale search radius max(h_i, h_j).
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "core/algo/sort_scan.h"
#include "core/exec/cpu_exec.h"
#include "core/particles/store.h"
#include "core/neighbors/near_flags.h"
#include "core/physics/sph_passes.h"

using namespace sph;

namespace {

struct Built {
  std::vector<Vec3> sorted;
  std::vector<int8_t> level_sorted;
  std::vector<uint32_t> start, end, perm, off;
  std::vector<uint8_t> near;  // SphConsts::level1_near
  GridGeom geom[2];
  int live = -1;
};

// Level-0 cells of h0 / cells_per_h (performance.cells_per_h), level-1 cells of h0 / 2.
Built build(const std::vector<Vec3>& pts, const std::vector<int8_t>& level, float h0, Vec3 origin, int ncell0,
            int cells_per_h = 1) {
  Built b;
  int n = int(pts.size());
  const int c = cells_per_h;
  b.geom[0] = GridGeom{origin, h0 / float(c), float(c) / h0, c * ncell0, c * ncell0, c * ncell0, 0};
  b.geom[1] = GridGeom{origin, 0.5f * h0, 2.f / h0, 2 * ncell0, 2 * ncell0, 2 * ncell0, b.geom[0].ncells()};
  uint32_t nkeys = b.geom[0].ncells() + b.geom[1].ncells();
  std::vector<int8_t> state(n, kStateDefault);
  std::vector<float> blend(n, 1.f);
  std::vector<uint32_t> keys(n), vals(n), ks(n), vs(n);
  int total = n;
  // Counts per cell as the core builds them: atomics in the keys pass.
  std::vector<int> count(nkeys, 0), off(nkeys + 1);
  // ... and the level-1 occupancy of the level-0 cells, marked there too.
  std::vector<uint8_t> near_keys(b.geom[0].ncells(), 0);
  KeysPass kp{pts.data(), level.data(), state.data(), blend.data(), keys.data(), vals.data(),
              {b.geom[0], b.geom[1]}, &total, nkeys, count.data(), near_keys.data(), c};
  CpuExec::for_each("keys", n, kp);
  RadixSorter<CpuExec> sorter;
  sorter.reserve(n);
  sorter.sort_pairs(keys.data(), vals.data(), ks.data(), vs.data(), n, bits_for(nkeys));
  b.start.assign(nkeys + 1, kEmptyCell);
  b.end.assign(nkeys + 1, 0);
  // Green's start/end ranges (the walked variant, as strategies' own grids use them).
  CellRangesPass cr{ks.data(), b.start.data(), b.end.data(), n, nkeys, &b.live};
  CpuExec::for_each("ranges", n, cr);
  // Dense offsets as the core builds them: an exclusive scan of the counts, whose total
  // is the live count; they must agree with the ranges cell by cell.
  Scanner<CpuExec>().exclusive_sum(count.data(), off.data(), int(nkeys), off.data() + nkeys);
  b.off.assign(off.begin(), off.end());
  EXPECT_EQ(off[nkeys], b.live);
  for (uint32_t k = 0; k < nkeys; ++k) {
    if (b.start[k] == kEmptyCell) {
      EXPECT_EQ(off[k + 1], off[k]) << "cell " << k;
    } else {
      EXPECT_EQ(uint32_t(off[k]), b.start[k]) << "cell " << k;
      EXPECT_EQ(uint32_t(off[k + 1]), b.end[k]) << "cell " << k;
    }
  }
  b.perm = vs;
  for (int i = 0; i < n; ++i) {
    b.sorted.push_back(pts[vs[i]]);
    b.level_sorted.push_back(level[vs[i]]);
  }
  b.near.assign(b.geom[0].ncells(), 0);
  // Reference: every level-1 particle marks its cells, in sorted order, one at a time.
  for (int i = 0; i < n; ++i)
    if (b.level_sorted[i] == 1) mark_level1_near(b.geom[0], b.near.data(), c, b.sorted[i]);
  EXPECT_EQ(near_keys, b.near);  // the keys pass marks what the reference marks
  return b;
}

void check_against_brute_force(const std::vector<Vec3>& pts, const std::vector<int8_t>& level, float h0, Vec3 origin,
                               int ncell, int cells_per_h, bool offsets, int lanes, bool lanes_take_rows);
// Every search variant: start/end walked or dense offsets, level-0 cells of h0, h0 / 2
// and h0 / 3 (with the level-1 occupancy skip marked to match), and teams of lanes that
// share a particle's candidates (performance.lanes_per_particle): together the lanes
// must visit every neighbour, and no candidate twice, whether they share each row's
// candidates or take whole rows (performance.lane_split = "rows").
void check_against_brute_force(const std::vector<Vec3>& pts, const std::vector<int8_t>& level, float h0, Vec3 origin,
                               int ncell) {
  struct Variant {
    const char* name;
    int cells_per_h;
    bool offsets;
    int lanes;
    bool rows = false;
  };
  const Variant variants[] = {{"start/end ranges", 1, false, 1},       {"dense offsets, cells_per_h 1", 1, true, 1},
                              {"dense offsets, cells_per_h 2", 2, true, 1}, {"dense offsets, cells_per_h 3", 3, true, 1},
                              {"dense offsets, cells_per_h 2, 4 lanes", 2, true, 4},
                              {"start/end ranges, 8 lanes", 1, false, 8}, {"dense offsets, 32 lanes", 1, true, 32},
                              {"dense offsets, cells_per_h 2, 4 lanes taking rows", 2, true, 4, true},
                              {"start/end ranges, 8 lanes taking rows", 1, false, 8, true},
                              {"dense offsets, 32 lanes taking rows", 1, true, 32, true}};
  for (const Variant& v : variants) {
    SCOPED_TRACE(v.name);
    check_against_brute_force(pts, level, h0, origin, ncell, v.cells_per_h, v.offsets, v.lanes, v.rows);
  }
}
void check_against_brute_force(const std::vector<Vec3>& pts, const std::vector<int8_t>& level, float h0, Vec3 origin,
                               int ncell, int cells_per_h, bool offsets, int lanes, bool lanes_take_rows) {
  Built b = build(pts, level, h0, origin, ncell, cells_per_h);
  int n = int(pts.size());
  ASSERT_EQ(b.live, n);
  const uint32_t* off = offsets ? b.off.data() : nullptr;
  GridView grids[2] = {GridView{b.geom[0], b.start.data(), b.end.data(), off},
                       GridView{b.geom[1], b.start.data(), b.end.data(), off}};
  for (GridView& g : grids) g.lanes_take_rows = lanes_take_rows;
  SphConsts C{};
  C.level_h[0] = h0;
  C.level_h[1] = 0.5f * h0;
  C.num_levels = 2;
  C.level1_near = b.near.data();
  C.level0_geom = b.geom[0];
  // The candidates' positions as the passes read them (NeighborPack::posh), for the
  // distance-pretested search (for_each_fluid_near).
  std::vector<Vec4> posh(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) posh[size_t(j)] = Vec4{b.sorted[j].x, b.sorted[j].y, b.sorted[j].z, C.level_h[b.level_sorted[j]]};
  int64_t pairs = 0, visited = 0, pretested = 0, whole = 0, shared = 0;
  for (int i = 0; i < n; ++i) {
    float hi = C.level_h[b.level_sorted[i]];
    // Whether j is a neighbour of i: within max(h_i, h_j) (Section 4.1).
    const auto is_pair = [&](int j) {
      const float hm = std::max(hi, C.level_h[b.level_sorted[j]]);
      return length2(b.sorted[i] - b.sorted[j]) <= hm * hm;
    };
    std::set<uint32_t> found, expect, candidates;
    for (int lane = 0; lane < lanes; ++lane) {
      RowSplit rows{lane, lanes - 1};
      std::vector<uint32_t> lane_pairs, near_pairs;  // this lane's neighbours in visiting order
      for_each_fluid_candidate(grids, C, b.sorted[i], hi, rows, [&](uint32_t j) {
        EXPECT_TRUE(candidates.insert(j).second) << "candidate " << j << " visited twice";
        ++visited;
        if (is_pair(int(j))) {
          EXPECT_TRUE(found.insert(j).second) << "duplicate " << j;
          lane_pairs.push_back(j);
        }
      });
      // The pretested search calls the body for fewer candidates but for every neighbour,
      // in the same order (so the passes' sums are the same bit for bit).
      for_each_fluid_near(grids, C, b.sorted[i], hi, rows, posh.data(), [&](uint32_t j) {
        ++pretested;
        if (is_pair(int(j))) near_pairs.push_back(j);
      });
      ASSERT_EQ(near_pairs, lane_pairs) << "particle " << i << ", lane " << lane;
    }
    for (int j = 0; j < n; ++j)
      if (is_pair(j)) expect.insert(uint32_t(j));
    ASSERT_EQ(found, expect) << "particle " << i;
    // Which lane visits each candidate of the level-0 walk, row by row (dense offsets):
    // with lane_split "rows" one lane takes every candidate of a row; otherwise the lanes
    // share a row of two candidates or more.
    if (offsets && lanes > 1) {
      const float r0 = fluid_search_radius(C, 0, b.sorted[i], hi);
      std::map<uint32_t, int> lane_of;
      for (int lane = 0; lane < lanes; ++lane) {
        RowSplit rows{lane, lanes - 1};
        grids[0].for_each_candidate(b.sorted[i], r0, rows, [&](uint32_t j) { lane_of[j] = lane; });
      }
      const GridGeom& g = b.geom[0];
      grids[0].for_each_row(b.sorted[i], r0, [&](int cy, int cz, int xl, int xh) {
        const uint32_t s0 = off[g.key_offset + g.linear(xl, cy, cz)], e0 = off[g.key_offset + g.linear(xh, cy, cz) + 1];
        if (e0 - s0 < 2) return;
        bool one = true;
        for (uint32_t j = s0; j < e0; ++j) {
          ASSERT_TRUE(lane_of.count(j)) << "candidate " << j << " of a walked row not visited";
          one = one && lane_of[j] == lane_of[s0];
        }
        (one ? whole : shared) += 1;
      });
    }
    pairs += int64_t(found.size());
  }
  EXPECT_GT(pairs, n);  // the sets are not trivially just "self"
  if (offsets && lanes > 1) {
    if (lanes_take_rows) {
      EXPECT_GT(whole, 0);
      EXPECT_EQ(shared, 0);  // every row of two candidates or more went to one lane
    } else {
      EXPECT_EQ(whole, 0);   // every such row was shared
      EXPECT_GT(shared, 0);
    }
  }
#if SPH_PRETEST
  // The pretest drops candidates beyond the radius (not with whole rows per lane, which
  // take the plain walk).
  if (lanes_take_rows && lanes > 1) EXPECT_EQ(pretested, visited);
  else EXPECT_LT(pretested, visited);
#else
#error "test_neighbors checks the distance pretest: build it with SPH_PRETEST=1 or 2 (tests/CMakeLists.txt)"
#endif
}

}  // namespace

TEST(NeighborSearch, RandomPointsMatchBruteForce) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<Vec3> pts;
  std::vector<int8_t> lvl;
  for (int i = 0; i < 1500; ++i) {
    pts.push_back({u(rng), u(rng), u(rng)});
    lvl.push_back(int8_t(i % 3 == 0));
  }
  check_against_brute_force(pts, lvl, 0.1f, Vec3{0, 0, 0}, 10);
}

TEST(NeighborSearch, ClusteredPointsMatchBruteForce) {
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0.f, 0.03f);
  std::vector<Vec3> pts;
  std::vector<int8_t> lvl;
  Vec3 centres[3] = {{0.2f, 0.2f, 0.2f}, {0.5f, 0.7f, 0.4f}, {0.8f, 0.3f, 0.9f}};
  for (int i = 0; i < 1500; ++i) {
    Vec3 c = centres[i % 3];
    pts.push_back({c.x + g(rng), c.y + g(rng), c.z + g(rng)});
    lvl.push_back(int8_t(i % 2));
  }
  check_against_brute_force(pts, lvl, 0.08f, Vec3{0, 0, 0}, 13);
}

TEST(NeighborSearch, CellBordersAndDomainEdges) {
  // A lattice exactly on cell borders (spacing = h/2), plus points outside the grid on
  // every side: clamped into border cells, still found.
  std::vector<Vec3> pts;
  std::vector<int8_t> lvl;
  const float h = 0.1f;
  for (int z = 0; z <= 10; ++z)
    for (int y = 0; y <= 10; ++y)
      for (int x = 0; x <= 10; ++x) {
        pts.push_back({x * 0.05f, y * 0.05f, z * 0.05f});
        lvl.push_back(int8_t((x + y + z) % 2));
      }
  for (float o : {-0.03f, 0.53f, 1.5f, -2.f}) {
    pts.push_back({o, 0.25f, 0.25f});
    pts.push_back({0.25f, o, 0.25f});
    pts.push_back({0.25f, 0.25f, o});
    for (int k = 0; k < 3; ++k) lvl.push_back(0);
  }
  check_against_brute_force(pts, lvl, h, Vec3{0, 0, 0}, 5);
}

// A particle that ran off (beyond 2^31 cells, or to +-inf, or NaN after a blow-up) lands in
// the border cell on its side, the same on both backends (the clamp is done in float; a
// float-to-int conversion of such values differs between x86 and CUDA).
TEST(NeighborSearch, RunawayParticlesLandInTheBorderCellOnTheirSide) {
  const GridGeom g{Vec3{0, 0, 0}, 0.1f, 10.f, 5, 6, 7, 0};
  const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
  auto cell = [&](float x, float y, float z) { return g.cell_of(Vec3{x, y, z}); };
  EXPECT_EQ(cell(0.25f, 0.35f, 0.45f).x, 2);
  EXPECT_EQ(cell(0.25f, 0.35f, 0.45f).y, 3);
  EXPECT_EQ(cell(0.25f, 0.35f, 0.45f).z, 4);
  for (float big : {1e12f, 3e9f, inf}) {
    const Int3 c = cell(big, big, big);
    EXPECT_EQ(c.x, 4) << big;
    EXPECT_EQ(c.y, 5) << big;
    EXPECT_EQ(c.z, 6) << big;
    const Int3 d = cell(-big, -big, -big);
    EXPECT_EQ(d.x, 0) << -big;
    EXPECT_EQ(d.y, 0) << -big;
    EXPECT_EQ(d.z, 0) << -big;
  }
  EXPECT_EQ(cell(nan, 0.05f, 0.05f).x, 0);
  EXPECT_EQ(g.key_of(Vec3{inf, inf, inf}), g.ncells() - 1);
}

TEST(NeighborSearch, RemovedParticlesSortToTheEndAndAreCounted) {
  std::vector<Vec3> pts = {{0.1f, 0.1f, 0.1f}, {0.2f, 0.2f, 0.2f}, {0.3f, 0.3f, 0.3f}, {0.4f, 0.4f, 0.4f}};
  std::vector<int8_t> lvl(4, 0), state = {kStateDefault, kStateDelete, kStateDelete, kStateInsert};
  std::vector<float> blend = {1.f, 0.f, 0.5f, 0.f};  // only particle 1 is gone (delete, Lambda = 0)
  GridGeom g{Vec3{0, 0, 0}, 0.1f, 10.f, 10, 10, 10, 0};
  uint32_t nkeys = g.ncells();
  std::vector<uint32_t> keys(4), vals(4), ks(4), vs(4), start(nkeys + 1, kEmptyCell), end(nkeys + 1);
  int total = 4, live = -1;
  std::vector<int> count(nkeys, 0), off(nkeys + 1);
  KeysPass kp{pts.data(), lvl.data(), state.data(), blend.data(), keys.data(), vals.data(), {g, g}, &total, nkeys,
              count.data()};
  CpuExec::for_each("keys", 4, kp);
  RadixSorter<CpuExec> s;
  s.sort_pairs(keys.data(), vals.data(), ks.data(), vs.data(), 4, bits_for(nkeys));
  CellRangesPass cr{ks.data(), start.data(), end.data(), 4, nkeys, &live};
  CpuExec::for_each("ranges", 4, cr);
  EXPECT_EQ(live, 3);
  EXPECT_EQ(vs[3], 1u);
  // The core's live count: the total of the per-cell counts (removed particles have none).
  Scanner<CpuExec>().exclusive_sum(count.data(), off.data(), int(nkeys), off.data() + nkeys);
  EXPECT_EQ(off[nkeys], 3);
}

// The reorder (ParticleStore::permute) moves every non-transient field by the
// permutation, through scratch arrays it swaps with the fields, and alternates the
// direction of its launches so that the arrays in use repeat every two calls (the CUDA
// backend keys recorded step graphs by them; World::step). Two stores: one with two
// extra 4-byte fields registered, as the Orthmann-Kolb blending does (always forwards:
// period 60), and a single-scale world's, whose adaptivity-only fields are not held and
// whose two 1-byte fields share one scratch array over the two rounds.
namespace {
void check_reorder(ParticleStore<CpuExec>& store) {
  const int n = 97;
  store.allocate(size_t(n));
  auto held = [&](size_t f) { return store.field_enabled(int(f)); };
  auto value = [](int at, size_t f, size_t k) { return static_cast<unsigned char>(at * 7 + int(f) * 13 + int(k)); };
  for (size_t f = 0; f < store.num_fields(); ++f) {
    if (!held(f)) {
      EXPECT_EQ(store.raw(int(f)), nullptr) << store.desc(int(f)).name;
      continue;
    }
    const size_t b = field_type_bytes(store.desc(int(f)).type);
    auto* d = static_cast<unsigned char*>(store.raw(int(f)));
    for (int i = 0; i < n; ++i)
      for (size_t k = 0; k < b; ++k) d[size_t(i) * b + k] = value(i, f, k);
  }
  std::vector<uint32_t> perm(n);
  for (int i = 0; i < n; ++i) perm[i] = uint32_t((i * 31 + 5) % n);  // 31 and 97 coprime
  // Field f holds at i what it held at src(i) (transient fields: not moved).
  auto expect_moved = [&](auto src) {
    for (size_t f = 0; f < store.num_fields(); ++f) {
      if (!held(f) || store.desc(int(f)).transient) continue;
      const size_t b = field_type_bytes(store.desc(int(f)).type);
      const auto* d = static_cast<const unsigned char*>(store.raw(int(f)));
      for (int i = 0; i < n; ++i)
        for (size_t k = 0; k < b; ++k)
          ASSERT_EQ(d[size_t(i) * b + k], value(src(i), f, k)) << store.desc(int(f)).name << " at " << i;
    }
  };
  std::vector<const void*> p0, p1, p2;
  store.buffer_pointers(p0);
  store.permute(perm.data(), n);
  store.buffer_pointers(p1);
  expect_moved([&](int i) { return int(perm[i]); });
  EXPECT_NE(p0, p1);
  store.permute(perm.data(), n);
  store.buffer_pointers(p2);
  EXPECT_EQ(p0, p2);  // period two
  expect_moved([&](int i) { return int(perm[perm[i]]); });  // the permutation applied twice
}
}  // namespace

TEST(Reorder, MovesEveryFieldAndItsArraysRepeatEveryTwoCalls) {
  {
    SCOPED_TRACE("two extra 4-byte fields");
    ParticleStore<CpuExec> store;
    store.register_field({"extra_a", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average});
    store.register_field({"extra_b", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average});
    check_reorder(store);
  }
  {
    SCOPED_TRACE("single scale: the adaptivity-only fields not held");
    ParticleStore<CpuExec> store;
    for (int f : {int(F_BORN), int(F_SURFACE), int(F_ENERGY), int(F_DECISION)}) store.disable_field(f);
    check_reorder(store);
  }
}

// BoundaryLevel::near (performance.boundary_skip): a search from a cell that near_flags
// marks 0 must not reach any occupied cell, for every radius up to rmax, from points in
// the grid, on cell faces and outside it; and the flags must leave cells to skip (else
// nothing here would be tested).
TEST(NearFlags, NoSkippedSearchCouldReachAnOccupiedCell) {
  const GridGeom g{Vec3{-0.3f, 0.f, 0.2f}, 0.1f, 10.f, 24, 20, 22, 0};
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  // A floor two cells thick and three small clusters.
  std::vector<Vec3> wall;
  for (int k = 0; k < 3000; ++k) wall.push_back({-0.3f + 2.4f * u(rng), 0.2f * u(rng), 0.2f + 2.2f * u(rng)});
  for (Vec3 c : {Vec3{0.5f, 1.0f, 1.0f}, Vec3{1.8f, 1.7f, 0.4f}, Vec3{-0.2f, 1.95f, 2.35f}})
    for (int k = 0; k < 20; ++k) wall.push_back({c.x + 0.05f * u(rng), c.y + 0.05f * u(rng), c.z + 0.05f * u(rng)});
  std::vector<uint32_t> keys;
  std::vector<Int3> cells;
  for (Vec3 p : wall) {
    keys.push_back(g.key_of(p));
    cells.push_back(g.cell_of(p));
  }
  const GridView view{g, nullptr, nullptr, nullptr};
  for (float rmax : {0.1f, 0.2f}) {
    SCOPED_TRACE("rmax " + std::to_string(rmax));
    const std::vector<uint8_t> near = near_flags(g, keys, rmax);
    ASSERT_EQ(near.size(), size_t(g.ncells()));
    int skipped = 0;
    for (int q = 0; q < 40000; ++q) {
      Vec3 x{-0.5f + 2.8f * u(rng), -0.2f + 2.4f * u(rng), 0.f + 2.6f * u(rng)};
      if (q % 4 == 0) x.x = -0.3f + 0.1f * float(int(u(rng) * 24));  // on a cell face
      if (q % 4 == 1) x.y = 0.1f * float(int(u(rng) * 20));
      const float r = rmax * (0.5f + 0.5f * u(rng));
      const Int3 c = g.cell_of(x);
      if (near[g.linear(c.x, c.y, c.z)]) continue;
      ++skipped;
      Int3 lo, hi;
      view.walk_box(x, r, lo, hi);
      for (const Int3& w : cells)
        ASSERT_FALSE(w.x >= lo.x && w.x <= hi.x && w.y >= lo.y && w.y <= hi.y && w.z >= lo.z && w.z <= hi.z)
            << "a skipped search from (" << x.x << ", " << x.y << ", " << x.z << ") with r " << r
            << " reaches the occupied cell (" << w.x << ", " << w.y << ", " << w.z << ")";
    }
    EXPECT_GT(skipped, 10000);
  }
}

// performance.neighbor_list = "row_bits": what the density pass records per neighbour
// (GridView::for_each_candidate_rows, RowBitsWriter) and what the force pass visits
// (for_each_row_bit) must be the neighbours of the search, in its order, for every
// particle whose bits did not overflow; the overflowed ones must be marked (they search
// again). Uniform points (bits fit), clustered points
// (some offsets beyond 7), points outside the grid (clamped into border cells), and cells
// of h / 3 (boxes of 7 x 7 rows: every particle overflows but some at the grid's faces).
namespace {
struct RowBitsCounts {
  int listed = 0, overflowed = 0;
};
void check_row_bits(const std::vector<Vec3>& pts, float h, int ncell, int cells_per_h, RowBitsCounts& c) {
  std::vector<int8_t> level(pts.size(), 0);
  Built b = build(pts, level, h, Vec3{0, 0, 0}, ncell, cells_per_h);
  const int n = int(pts.size());
  const GridView g{b.geom[0], nullptr, nullptr, b.off.data()};
  // Seven planes of one word per particle, holding garbage as a scratch array does.
  std::vector<std::vector<uint32_t>> planes(RowBitsView::kWords, std::vector<uint32_t>(static_cast<size_t>(n), 0xdeadbeefu));
  RowBitsView B;
  for (int w = 0; w < RowBitsView::kWords; ++w) B.base[w] = planes[size_t(w)].data();
  std::vector<std::vector<uint32_t>> searched(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {  // the density pass: every particle's bits first
    const Vec3 x = b.sorted[size_t(i)];
    RowBitsWriter wr{B, i};
    std::vector<uint32_t> again;
    g.for_each_candidate_rows(x, h, [&](uint32_t j, int row, uint32_t o) {
      if (length2(x - b.sorted[j]) < h * h) {
        searched[size_t(i)].push_back(j);
        wr.add(row, o);
      }
    });
    wr.finish();
    // The same candidates in the same order as the one-lane search.
    g.for_each_candidate(x, h, [&](uint32_t j) {
      if (length2(x - b.sorted[j]) < h * h) again.push_back(j);
    });
    ASSERT_EQ(again, searched[size_t(i)]) << "particle " << i;
  }
  for (int i = 0; i < n; ++i) {  // the force pass
    Int3 lo, hi;
    g.walk_box(b.sorted[size_t(i)], h, lo, hi);
    std::vector<uint32_t> read;
    if (for_each_row_bit(B, i, g, lo, [&](uint32_t j) { read.push_back(j); })) {
      ++c.listed;
      ASSERT_EQ(read, searched[size_t(i)]) << "particle " << i;
    } else {
      ++c.overflowed;
      EXPECT_TRUE(read.empty());
    }
  }
}
}  // namespace

TEST(NeighborRowBits, VisitTheSearchsNeighboursInItsOrder) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::normal_distribution<float> gs(0.f, 0.15f);
  std::vector<Vec3> uniform, clustered;
  for (int i = 0; i < 3000; ++i) uniform.push_back({u(rng), u(rng), u(rng)});
  for (int i = 0; i < 40; ++i) uniform.push_back({-0.2f + 0.01f * float(i), 1.3f, 0.5f});  // beyond the grid
  for (int i = 0; i < 3000; ++i) clustered.push_back({0.5f + gs(rng), 0.5f + gs(rng), 0.5f + gs(rng)});
  {
    SCOPED_TRACE("uniform, cells of h / 2");
    RowBitsCounts c;
    ASSERT_NO_FATAL_FAILURE(check_row_bits(uniform, 0.1f, 10, 2, c));
    EXPECT_GT(c.listed, 2900);  // nearly all fit
  }
  {
    SCOPED_TRACE("clustered, cells of h / 2");
    RowBitsCounts c;
    ASSERT_NO_FATAL_FAILURE(check_row_bits(clustered, 0.1f, 10, 2, c));
    EXPECT_GT(c.listed, 0);
    EXPECT_GT(c.overflowed, 100);  // crowded rows: offsets beyond 7
  }
  {
    SCOPED_TRACE("uniform, cells of h / 3 (7 x 7 rows)");
    RowBitsCounts c;
    ASSERT_NO_FATAL_FAILURE(check_row_bits(uniform, 0.1f, 10, 3, c));
    EXPECT_GT(c.overflowed, 2500);  // all but some clamped at the grid's faces, whose boxes shrink
  }
}

// The reorder's scratch offers the seven planes a single-scale world's row bits need,
// each within one scratch array and no two overlapping, and writing all of them leaves
// the fields alone.
TEST(NeighborRowBits, SingleScaleScratchHoldsSevenWords) {
  ParticleStore<CpuExec> store;
  for (int f : {int(F_BORN), int(F_SURFACE), int(F_ENERGY), int(F_DECISION)}) store.disable_field(f);
  const int cap = 100;
  store.allocate(cap);
  uint32_t* base[8];
  const int n = store.scratch_words(base, 8);
  ASSERT_GE(n, RowBitsView::kWords);
  std::vector<uint32_t*> sorted(base, base + n);
  std::sort(sorted.begin(), sorted.end());
  for (int k = 1; k < n; ++k) EXPECT_GE(sorted[size_t(k)] - sorted[size_t(k) - 1], cap) << "planes overlap";
  // Every field a single-scale world holds keeps its values (under ASan, in CI, a plane
  // beyond its scratch array would also fail here).
  auto fill = [&](bool check) {
    for (int i = 0; i < cap; ++i) {
      const float f = float(i);
      if (!check) {
        store.template get<Vec3>(F_POS)[i] = Vec3{f, 1.f, 2.f};
        store.template get<Vec3>(F_VEL)[i] = Vec3{3.f, f, 4.f};
        store.template get<float>(F_MASS)[i] = f;
        store.template get<float>(F_H)[i] = 2.f * f;
        store.template get<float>(F_BLEND)[i] = 3.f * f;
        store.template get<int8_t>(F_LEVEL)[i] = int8_t(i % 2);
        store.template get<int8_t>(F_STATE)[i] = int8_t(i % 3);
        store.template get<int64_t>(F_ID)[i] = i;
        continue;
      }
      EXPECT_EQ(store.template get<Vec3>(F_POS)[i].x, f);
      EXPECT_EQ(store.template get<Vec3>(F_VEL)[i].y, f);
      EXPECT_EQ(store.template get<float>(F_MASS)[i], f);
      EXPECT_EQ(store.template get<float>(F_H)[i], 2.f * f);
      EXPECT_EQ(store.template get<float>(F_BLEND)[i], 3.f * f);
      EXPECT_EQ(store.template get<int8_t>(F_LEVEL)[i], int8_t(i % 2));
      EXPECT_EQ(store.template get<int8_t>(F_STATE)[i], int8_t(i % 3));
      EXPECT_EQ(store.template get<int64_t>(F_ID)[i], i);
    }
  };
  fill(false);
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < cap; ++i) base[k][i] = 0xffffffffu;
  fill(true);
}
