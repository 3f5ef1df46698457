// The per-particle passes of one WCSPH step (Section 3 of the paper, extended to two
// scales by Eq. 6 and blended by Eq. 8). Each pass is a trivially copyable functor run
// by Exec::for_each on either backend: gather formulations only, no atomics.
#pragma once
#include <cstdint>

#include "core/base/atomic.h"
#include "core/base/vec.h"
#include "core/neighbors/grid.h"
#include "core/neighbors/staged.h"
#include "core/particles/fields.h"
#include "core/physics/kernels.h"

namespace sph {

struct ParticleView {
  Vec3* pos;
  Vec3* vel;
  float* mass;
  float* h;
  float* rho;
  float* p;
  int8_t* level;
  int8_t* state;
  float* blend;
  int64_t* id;
  int* born;
  int8_t* surface;
  float* energy;
  int* nbrs;
};

// Boundary particles, one sampling per particle level: level l walls are sampled at the
// spacing of level-l fluid (times resolution.boundary_spacing_ratio) on a grid of cell
// h_l, and fluid particles of level l see only those. Coarse particles then never loop
// over the fine wall sampling that only the fine particles need.
struct BoundaryLevel {
  const Vec3* pos = nullptr;
  const int* object = nullptr;
  GridView grid;     // cells of h_l
  float psi = 0.f;   // boundary volume (Akinci et al. 2012), one value per level
  int count = 0;
  // Optional (performance.boundary_skip): per cell of grid, 1 where a boundary particle
  // lies within the reach of a search from it (near_flags, core/neighbors/near_flags.h). The
  // density and force passes skip the walk of the wall's cells where it is 0: that walk
  // would visit only empty cells, so the sums are unchanged bit for bit. The reach is
  // that of the largest support a particle of this level can have (h_l, or h_L for fine
  // particles with "gather" supports); the engine never gives one more.
  const uint8_t* near = nullptr;
  SPH_HD SPH_INLINE bool may_be_near(Vec3 x) const {
    if (!near) return true;
    const Int3 c = grid.g.cell_of(x);
    return near[grid.g.linear(c.x, c.y, c.z)] != 0;
  }
};
struct BoundaryView {
  BoundaryLevel level[2];
};

// Solid geometry for the collision safeguard after integration (Mueller et al. 2003
// treat container walls the same way): boundary particles carry the physics, this only
// keeps a particle that was driven through a wall from leaving the tank or entering an
// obstacle (how often it acts is not counted yet).
constexpr int kMaxSolids = 8;
struct SolidShape {
  int type;  // 0 box, 1 vertical cylinder
  Vec3 lo, hi;      // box corners / cylinder bounding box
  Vec3 base;        // cylinder base centre
  float radius, height;
};
struct SolidSet {
  Vec3 tank_lo, tank_hi;
  int open_top;
  int up;
  int count;
  SolidShape s[kMaxSolids];
};

// Pushes x out of every solid and into the tank; removes the velocity component that
// points into the surface it was pushed out of. With margin > 0 the solids count as
// grown (and the tank as shrunk) by margin: SplitPass keeps children that far off walls.
SPH_HD SPH_INLINE void collide(const SolidSet& S, Vec3& x, Vec3& v, float margin = 0.f) {
  for (int a = 0; a < 3; ++a) {
    const float lo = S.tank_lo[a] + margin, hi = S.tank_hi[a] - margin;
    if (x[a] < lo) { x[a] = lo; if (v[a] < 0.f) v[a] = 0.f; }
    if (x[a] > hi && !(S.open_top && a == S.up)) { x[a] = hi; if (v[a] > 0.f) v[a] = 0.f; }
  }
  for (int k = 0; k < S.count; ++k) {
    const SolidShape& o = S.s[k];
    const Vec3 lo{o.lo.x - margin, o.lo.y - margin, o.lo.z - margin}, hi{o.hi.x + margin, o.hi.y + margin, o.hi.z + margin};
    if (x.x <= lo.x || x.x >= hi.x || x.y <= lo.y || x.y >= hi.y || x.z <= lo.z || x.z >= hi.z) continue;
    if (o.type == 0) {
      // nearest face of the box
      int best_a = 0, best_s = 0;
      float best = 1e30f;
      for (int a = 0; a < 3; ++a) {
        float dl = x[a] - lo[a], dh = hi[a] - x[a];
        if (dl < best) { best = dl; best_a = a; best_s = -1; }
        if (dh < best) { best = dh; best_a = a; best_s = 1; }
      }
      x[best_a] = best_s < 0 ? lo[best_a] : hi[best_a];
      if (v[best_a] * float(best_s) < 0.f) v[best_a] = 0.f;
    } else {
      int a0 = (S.up + 1) % 3, a1 = (S.up + 2) % 3;
      float dx = x[a0] - o.base[a0], dz = x[a1] - o.base[a1];
      float r = sqrtf(dx * dx + dz * dz);
      const float radius = o.radius + margin, top = o.base[S.up] + o.height + margin;
      if (r >= radius) continue;
      if (top - x[S.up] < radius - r) {  // closer to the top cap
        x[S.up] = top;
        if (v[S.up] < 0.f) v[S.up] = 0.f;
      } else {
        float nx = r > 1e-9f ? dx / r : 1.f, nz = r > 1e-9f ? dz / r : 0.f;
        x[a0] = o.base[a0] + nx * radius;
        x[a1] = o.base[a1] + nz * radius;
        float vn = v[a0] * nx + v[a1] * nz;
        if (vn < 0.f) { v[a0] -= vn * nx; v[a1] -= vn * nz; }
      }
    }
  }
}

struct SphConsts {
  float rho0, B, gamma;
  float mu;         // dynamic viscosity (Pa s), Eq. 3
  float av_alpha;   // optional Monaghan artificial viscosity
  float c0;         // speed of sound (m/s)
  float cohesion;   // Akinci 2013 gamma
  Vec3 g;
  float dt;
  float vel_alpha;  // Eq. 10 (0 = off)
  float level_h[2];  // support radius of each level
  int num_levels;
  int density_kernel;  // DensityKernel
  // Least search radius of every fluid grid: 0, or h_L with "gather" (kMixedGather), where
  // a fine particle's neighbour may have a larger support than its own and both must
  // find each other for the pair forces to stay antisymmetric.
  float gather_reach = 0.f;
  // Widening of the search of each fluid grid: none (nullptr), or on the second step of a
  // multi-rate pair (adaptivity.multi_rate), which keeps the first step's sort, the float
  // bits (in device memory) of how far the particles of each grid's level have moved
  // since that sort at most (SkinPackPass measures it), so that the old cells still hold
  // every neighbour.
  const uint32_t* search_skin = nullptr;
  int grad_correction; // scalar kernel-gradient normalisation of pressure forces
  // Per level-0 cell: 1 if a level-1 particle lies within h_L of it (KeysPass marks it).
  // A level-0 particle skips the level-1 grid (125 cells of h_H) where this is 0.
  const uint8_t* level1_near;
  GridGeom level0_geom;
  SolidSet solids;
};

// Weight of neighbour j's contribution to particle i: Lambda_j (Eq. 8), for every pair.
SPH_HD SPH_INLINE float blend_weight(int8_t /*si*/, int8_t /*sj*/, float lambda_j) { return lambda_j; }

// The radius that grid l is searched with for a particle at x with support hi, or a
// negative value where the search of that grid is skipped (no level-1 particle near).
SPH_HD SPH_INLINE float fluid_search_radius(const SphConsts& C, int l, Vec3 x, float hi) {
  float r = hi > C.level_h[l] ? hi : C.level_h[l];
  if (C.gather_reach > r) r = C.gather_reach;
  if (C.search_skin) r += float_of_bits32(C.search_skin[l]);
  // (CrossingTest, performance.heavy_lanes, restates when this search widens: keep both.)
  if (l == 1 && C.level1_near && hi > C.level_h[1]) {
    Int3 c = C.level0_geom.cell_of(x);
    if (!C.level1_near[C.level0_geom.linear(c.x, c.y, c.z)]) return -1.f;
  }
  return r;
}
// Visit every fluid neighbour candidate j of a particle at x with support hi, across
// both scale grids, each searched with the radius max(hi, h_level) that can contain a
// neighbour (Section 4.1: j is a neighbour when |xi - xj| <= max(hi, hj)).
template <class F>
SPH_HD SPH_INLINE void for_each_fluid_candidate(const GridView* grids, const SphConsts& C, Vec3 x, float hi,
                                                RowSplit& rows, F&& f) {
  for (int l = 0; l < C.num_levels; ++l) {
    const float r = fluid_search_radius(C, l, x, hi);
    if (r >= 0.f) grids[l].for_each_candidate(x, r, rows, f);
  }
}
// The same candidates, f called only for those within the search radius of their grid
// (GridView::for_each_near; posh: the candidates' positions, NeighborPack::posh). Every
// neighbour (|x - xj| < max(hi, hj)) is among them, in the same order.
template <class F>
SPH_HD SPH_INLINE void for_each_fluid_near(const GridView* grids, const SphConsts& C, Vec3 x, float hi,
                                           RowSplit& rows, const Vec4* posh, F&& f) {
  const auto pos = [posh](uint32_t j) { return xyz(load4(posh, j)); };
  for (int l = 0; l < C.num_levels; ++l) {
    const float r = fluid_search_radius(C, l, x, hi);
    if (r >= 0.f) grids[l].for_each_near(x, r, rows, pos, f);
  }
}
template <class F>
SPH_HD SPH_INLINE void for_each_fluid_candidate(const GridView* grids, const SphConsts& C, Vec3 x, float hi, F&& f) {
  RowSplit all;
  for_each_fluid_candidate(grids, C, x, hi, all, f);
}

// Partial sums of a team pass: N floats that the lanes of a team add together.
template <int K>
struct TeamAcc {
  static constexpr int N = K;
  float v[K];
};

// Marks the level-0 cells around every level-1 particle (see SphConsts::level1_near):
// reach cells each way, the number of level-0 cells that h_L spans (performance.cells_per_h).
SPH_HD SPH_INLINE void mark_level1_near(const GridGeom& g0, uint8_t* near, int reach, Vec3 x) {
  Int3 c = g0.cell_of(x);
  for (int dz = -reach; dz <= reach; ++dz)
    for (int dy = -reach; dy <= reach; ++dy)
      for (int dx = -reach; dx <= reach; ++dx) {
        int cx = c.x + dx, cy = c.y + dy, cz = c.z + dz;
        if (cx < 0 || cy < 0 || cz < 0 || cx >= g0.nx || cy >= g0.ny || cz >= g0.nz) continue;
        near[g0.linear(cx, cy, cz)] = 1;  // benign race: every writer stores 1
      }
}

// Cell keys of every particle (removed particles get the invalid key) and, when count
// is set, the particles per cell by integer atomics (exact whatever the order): an
// exclusive scan of the counts then gives the dense offsets of GridView::off, with the
// live count as its total. No start/end ranges are built for the fluid grids.
struct KeysPass {
  const Vec3* pos;
  const int8_t* level;
  const int8_t* state;
  const float* blend;
  uint32_t* keys;
  uint32_t* vals;
  GridGeom geom[2];
  const int* total;     // particles in the buffer (live + appended this step)
  uint32_t invalid_key;  // sorts after every cell key
  int* count = nullptr;  // per key, zeroed before the pass (optional)
  // Optional: the level-1 occupancy of the level-0 cells (SphConsts::level1_near), zeroed
  // before the pass, marked from the live level-1 particles here rather than in a pass of
  // its own after the reorder (the cells depend on positions only, not on their order).
  uint8_t* level1_near = nullptr;
  int near_reach = 1;
  // Counting sort (performance.sort = "counting"; CountingPlacePass): vals gets each
  // particle's rank in its cell, the count before its own atomic increment, instead of
  // its index. Removed particles count in the extra slot count[invalid_key] (the exclusive
  // scan ignores the last input, so the live count is unchanged); entries past the total
  // get no rank (they keep their own slot).
  bool ranks = false;
  SPH_HD void operator()(int i) const {
    uint32_t k = invalid_key;
    const int tot = *total;
    if (i < tot) {
      if (!is_removed(state[i], blend[i])) k = geom[level[i]].key_of(pos[i]);
    }
    keys[i] = k;
    if (ranks) {
      vals[i] = i < tot ? uint32_t(atomic_add_i(count + k, 1)) : 0u;
    } else {
      vals[i] = uint32_t(i);
      if (count && k != invalid_key) atomic_add_i(count + k, 1);
    }
    if (level1_near && k != invalid_key && level[i] == 1) mark_level1_near(geom[0], level1_near, near_reach, pos[i]);
  }
};

// Counting sort by cell (after Hoetzlein 2014, "Fast Fixed-Radius Nearest Neighbors:
// Interactive Million-Particle Fluids", GTC): the keys pass has counted the particles per
// cell with atomics and given each its rank, the exclusive scan of the counts gives the
// cell offsets, and each particle lands at offset + rank. No radix sort runs: two
// launches that move 4-byte indices replace CUB's histogram and digit passes. The atomic
// ranks follow the order in which threads arrive, so CountingStablePass then orders each
// cell by original index: the result is exactly the stable radix sort's.
struct CountingPlacePass {
  const uint32_t* keys;   // the keys pass's cell keys (invalid_key for removed particles)
  const uint32_t* ranks;  // the keys pass's ranks within the cell
  const int* off;         // scanned counts; off[invalid_key] is the live count
  const int* total;       // particles in the buffer before the sort
  uint32_t* slot_of;      // out: slot_of[offset + rank] = original index
  SPH_HD void operator()(int i) const {
    const uint32_t s = i < *total ? uint32_t(off[keys[i]]) + ranks[i] : uint32_t(i);
    slot_of[s] = uint32_t(i);
  }
};

// Orders each cell's entries of CountingPlacePass by original index (their rank among the
// cell's entries, a loop over the cell: about 8 entries with cells of h, 1 with cells of
// h/2), writing the permutation and the sorted keys. Removed particles, and the entries
// past the total, keep the atomic order: the reorder drops them (the new total is the live
// count) and nothing reads past it.
struct CountingStablePass {
  const uint32_t* keys;    // cell keys by original index
  const uint32_t* placed;  // CountingPlacePass's output
  const int* off;
  const int* total;
  uint32_t invalid_key;
  uint32_t* keys_out;  // sorted keys
  uint32_t* perm;      // sorted position -> original index (the reorder's gather)
  SPH_HD void operator()(int q) const {
    const uint32_t p = placed[q];
    const uint32_t k = keys[p];
    if (int(p) >= *total || k == invalid_key) {
      perm[q] = p;
      keys_out[q] = invalid_key;
      return;
    }
    const int s = off[k], e = off[k + 1];
    int r = 0;
    for (int j = s; j < e; ++j) r += placed[j] < p ? 1 : 0;
    perm[s + r] = p;
    keys_out[s + r] = k;
  }
};

// After the scan of the cell counts: the live count is the last offset, and after the
// reorder (which compacts removed particles) it is also the total.
struct LiveCountsPass {
  const int* last_offset;
  int* live;
  int* total;
  SPH_HD void operator()(int) const { *live = *total = *last_offset; }
};

// performance.team_groups (WorldImpl::group_order), after the reorder: flag(i) = 1 where
// sorted particle i is live and, with nbrs, had at least min_nbrs neighbours in the last
// density pass, or else lies in a cell with a wall particle within reach of its level
// (BoundaryLevel::may_be_near). The neighbour count is transient (the reorder skips it),
// so it is still in the order before the sort, which perm (sorted position -> old index)
// maps back to. With `flag` set it reads what GroupFlagPass wrote there instead: the
// grouping by neighbours needs that, because the order pass overwrites perm, and the
// walls' flags are faster stored too (computed inside CUB's scan they cost 37 us a step
// on high_res, bench/RESULTS.md, 30th session). Unset, it computes the flag (GroupFlagPass).
struct GroupFlag {
  const uint32_t* perm;
  const int* nbrs;  // null: group by walls
  int min_nbrs;
  const Vec3* pos;
  const int8_t* level;
  BoundaryView bnd;
  const int* live;
  const int* flag = nullptr;  // the flags GroupFlagPass wrote (grouping by neighbours)
  SPH_HD int operator()(int i) const {
    if (flag) return flag[i];
    bool f = false;
    if (i < *live) f = nbrs ? nbrs[perm[i]] >= min_nbrs : bnd.level[level[i]].may_be_near(pos[i]);
    return f ? 1 : 0;
  }
};
// The stored flags as the scan's values (Scanner::exclusive_sum_of): a functor of one
// pointer, where GroupFlag, which holds the boundary views, made CUB's scan take 25 us on
// high_res against 10 for a scan of ints (H200, ncu, bench/RESULTS.md, 30th session).
struct IntsAt {
  const int* p;
  SPH_HD int operator()(int i) const { return p[i]; }
};
struct GroupFlagPass {
  GroupFlag f;  // its own flag unset
  int* flag;
  SPH_HD void operator()(int i) const { flag[i] = f(i); }
};

// The order the density and force passes take the live particles in: the flagged ones
// first, at their offsets ex[i] of the exclusive scan of the flags, then the others, each
// group in sorted order. The flagged count (the scan's total) goes to *first.
struct GroupOrderPass {
  GroupFlag f;
  const int* ex;
  int* first;
  int* order;
  SPH_HD void operator()(int i) const {  // i < *f.live
    const int last = *f.live - 1;
    const int nf = ex[last] + f(last);  // the scan's total, a broadcast read in every thread
    if (i == 0) *first = nf;
    order[f(i) ? ex[i] : nf + i - ex[i]] = i;
  }
};

// Green 2008 cell ranges from sorted keys; also counts the live particles. The core's
// fluid grids use dense offsets instead (KeysPass counts); this serves grids that
// strategies and tests build themselves.
struct CellRangesPass {
  const uint32_t* keys;
  uint32_t* start;
  uint32_t* end;
  int n;  // entries sorted (capacity)
  uint32_t invalid_key;
  int* live;  // out: number of live particles (first invalid key)
  SPH_HD void operator()(int i) const {
    uint32_t k = keys[i];
    uint32_t prev = i > 0 ? keys[i - 1] : invalid_key;
    if (k != invalid_key) {
      if (k != prev) start[k] = uint32_t(i);
      if (i == n - 1 || keys[i + 1] != k) end[k] = uint32_t(i + 1);
      if (i == n - 1) *live = n;
    } else if (i == 0 || prev != invalid_key) {
      *live = i;
    }
  }
};

// performance.neighbor_list = "row_bits" (single-scale worlds, one lane per particle): a
// neighbour list of one bit per candidate, no index stored. The density pass's walk box
// (GridView::walk_box) has at most 5 x 5 rows of cells (cells of h / 2), and a
// neighbour lies at offset o of its row's whole range (GridView::for_each_candidate_rows);
// neighbour (row, o) with o < 8 sets bit 8 row + o of the particle's 200 bits, held in
// seven 32-bit words. The force pass visits the set bits in order, loading a row's first
// candidate once per row with a neighbour: the same j in the same order as the search,
// so the same sums bit for bit, in one loop over the particle's neighbours (the pair
// body at nearly full warps; bench/RESULTS.md, 29th session) and 28 B per particle.
// The words need no memory of their own where the particle store's reorder scratch,
// free between the reorder and the next step's, has seven words per particle
// (ParticleStore::scratch_words); word w of particle i is base[w][i]. A
// particle with a neighbour beyond o = 7 or a box of more rows sets kRowBitsOverflow
// and searches in the force pass.
struct RowBitsView {
  static constexpr int kPerRow = 8;                     // bits per row: offsets 0..7
  static constexpr int kRowsPerWord = 32 / kPerRow;     // 4
  static constexpr int kWords = (GridView::kRowBitsRows + kRowsPerWord - 1) / kRowsPerWord;  // 7
  // The overflow mark's bit 31 of the last word lies beyond the last row's bits.
  static_assert(GridView::kRowBitsRows * kPerRow <= 32 * kWords - 1, "no bit left for kRowBitsOverflow");
  uint32_t* base[kWords] = {};  // planes of one word per particle of capacity
  // Word w of particle i (w need not be known at compile time: a chain of selects, not an
  // indexed load of the kernel's parameters).
  SPH_HD SPH_INLINE uint32_t* at(int w, int i) const {
    uint32_t* p = base[0];
#if defined(__CUDACC__)
#pragma unroll
#endif
    for (int k = 1; k < kWords; ++k)
      if (w == k) p = base[k];
    return p + i;
  }
};
constexpr uint32_t kRowBitsOverflow = 0x80000000u;  // in word 6 (rows 25-27 do not exist): search
// Writes one particle's row bits as the density pass accepts its neighbours, rows in the
// walk's (increasing) order: each word is stored once, when the walk has passed it.
struct RowBitsWriter {
  const RowBitsView& B;
  int i;
  int w = 0;
  uint32_t m = 0;
  bool over = false;
  SPH_HD SPH_INLINE void add(int row, uint32_t o) {
    if (row >= GridView::kRowBitsRows || o >= uint32_t(RowBitsView::kPerRow)) {
      over = true;
      return;
    }
    const int wi = row / RowBitsView::kRowsPerWord;
    while (w < wi) {
      *B.at(w, i) = m;
      m = 0u;
      ++w;
    }
    m |= 1u << ((row % RowBitsView::kRowsPerWord) * RowBitsView::kPerRow + int(o));
  }
  SPH_HD SPH_INLINE void finish() {
    while (w < RowBitsView::kWords - 1) {
      *B.at(w, i) = m;
      m = 0u;
      ++w;
    }
    *B.at(RowBitsView::kWords - 1, i) = over ? (m | kRowBitsOverflow) : m;
  }
};
// Calls f(j) for the neighbours particle i's row bits name, in order, or returns false
// (nothing called) where its density pass overflowed. lo: the corner of i's walk box.
template <class F>
SPH_HD SPH_INLINE bool for_each_row_bit(const RowBitsView& B, int i, const GridView& g, Int3 lo, F&& f) {
  const uint32_t top = *B.at(RowBitsView::kWords - 1, i);
  if (top & kRowBitsOverflow) return false;
  int w = 0, cur = -1;
  uint32_t m = *B.at(0, i), first = 0u;
  for (;;) {
    while (m == 0u && w < RowBitsView::kWords - 1) {
      ++w;
      m = w == RowBitsView::kWords - 1 ? top : *B.at(w, i);
    }
    if (m == 0u) break;
    const int bit = int(GridView::lowest_bit(m));
    m &= m - 1u;
    const int row = RowBitsView::kRowsPerWord * w + bit / RowBitsView::kPerRow;
    if (row != cur) {
      cur = row;
      first = g.row_base(lo, row);
    }
    f(first + uint32_t(bit % RowBitsView::kPerRow));
  }
  return true;
}

// The neighbour lists a density pass writes for its force pass (template argument kList).
enum : int { kListOff = 0, kListSlots = 1, kListRowBits = 2 };

// Packed copies of what a neighbour contributes, rebuilt every step after the sort, so
// that the neighbour loops of DensityPass and ForcesPass make three 128-bit loads per
// candidate instead of about twelve scalar ones (issue 8):
//   posh = (x, y, z, h), velw = (v, Lambda m), aux = (rho, p / rho^2, 1 / F, p).
// Every packed value is computed exactly as the loops computed it before (the same
// float operations), so results are bit-identical to the unpacked loops.
struct NeighborPack {
  Vec4* posh = nullptr;
  Vec4* velw = nullptr;
  Vec4* aux = nullptr;
  // performance.neighbor_list: with T lanes per particle, lane l of DensityPassT<kListSlots>
  // writes its k-th accepted neighbour (within max(h_i, h_j), in its search order, i
  // itself included) to slot k T + l, list[(k T + l) * stride + i], for k < slots / T;
  // then kListEnd after the last one if there is room, or kListOverflow in its first slot
  // if it accepted more than fit. ForcesPassT<kListSlots>'s lane l reads its slots back
  // instead of searching its share of the cells, or searches where it finds the mark.
  uint32_t* list = nullptr;
  int slots = 0;
  int64_t stride = 0;  // the particle capacity: slot k of every particle is one row
  RowBitsView bits;    // performance.neighbor_list = "row_bits" (RowBitsWriter)
};
constexpr uint32_t kListEnd = 0xffffffffu;       // no further neighbour for this lane
constexpr uint32_t kListOverflow = 0xfffffffeu;  // this lane's neighbours did not fit: search
// Slots of each of a particle's lanes (0: the lanes outnumber the slots and search).
SPH_HD SPH_INLINE int list_per_lane(const NeighborPack& K, const RowSplit& rows) { return K.slots / (rows.mask + 1); }
// Slot k of lane `lane` of particle i.
SPH_HD SPH_INLINE int64_t list_slot(const NeighborPack& K, int k, const RowSplit& rows, int i) {
  return (int64_t(k) * (rows.mask + 1) + rows.lane) * K.stride + i;
}
struct PackPass {
  ParticleView P;
  NeighborPack K;
  SPH_HD void operator()(int i) const {
    const Vec3 x = P.pos[i], v = P.vel[i];
    K.posh[i] = Vec4{x.x, x.y, x.z, P.h[i]};
    K.velw[i] = Vec4{v.x, v.y, v.z, blend_weight(kStateDefault, P.state[i], P.blend[i]) * P.mass[i]};
  }
};
// The pack of the second step of a multi-rate pair that keeps the first step's sort
// (adaptivity.multi_rate): before PackPass overwrites a particle's packed position, which
// still holds where it was sorted (the first step's pack), the distance it has moved since
// raises the maximum of its level, skin[level] (float bits, zeroed before the launch). A
// neighbour j of a particle i at x_i is then in the old cells of the box of radius
// max(h_i, h_j) + skin[level j] around x_i: |x_i - x_j(sorted)| <= |x_i - x_j| + skin.
// The second step's searches widen by it (SphConsts::search_skin). A move is taken as at
// most `bound` of its level, 2 alpha h_l (Eq. 10's cap on a step's move, doubled for a
// collision): no finite state exceeds it, and a NaN or a runaway particle, which the
// guards stop, then cannot turn every search into a walk of the whole grid.
struct SkinPackPass {
  PackPass pack;
  uint32_t* skin;
  float bound[2];
  SPH_HD void operator()(int i) const {
    const Vec4 old = pack.K.posh[i];
    pack(i);
    const Vec3 x = pack.P.pos[i];
    const bool fine = pack.P.level[i] != 0;
    // The move, raised by 1e-4 of itself (the search's own slack, GridView::inflated2) so
    // that the rounding of a fast square root cannot leave the skin under the true move.
    float d = length(x - xyz(old)) * 1.0001f;
    if (!(d <= bound[fine])) d = bound[fine];  // (NaN too)
    const uint32_t b = bits_of_float(d);
    atomic_max_u32(&skin[0], fine ? 0u : b);
    atomic_max_u32(&skin[1], fine ? b : 0u);
  }
};
// physics.mixed_kernel = "gather" (kernels.h, kMixedGather): the support a high-resolution
// particle sums its density with, from the distance d to its nearest low-resolution
// particle: h_L for d <= h_L, h_H beyond 1.5 h_L, linear in between, so that it changes
// continuously as particles move (a switch from h_L to h_H kicked the particle that
// switched). Written into the packed positions (posh.w), which DensityPass and
// ForcesPass read for h_i and h_j. Reads posh of level-0 particles and writes posh.w of
// level-1 ones only: no race. That is also what makes load4 (the read-only cache, __ldg,
// on CUDA) safe here: no element read through it by one thread is written by another
// during this launch. Widening the search to level-1 particles would break that; use
// plain loads then.
struct GatherSupportPass {
  const int8_t* level;
  NeighborPack K;
  GridView g0;  // level-0 cells (h_L)
  float hL, hH;
  SPH_HD void operator()(int i) const {
    if (level[i] != 1) return;
    const Vec4 pi = load4(K.posh, i);
    const Vec3 x = xyz(pi);
    const float reach = 1.5f * hL;
    float d2min = reach * reach;
    g0.for_each_candidate(x, reach, [&](uint32_t j) {
      const float d2 = length2(x - xyz(load4(K.posh, j)));
      if (d2 < d2min) d2min = d2;
    });
    const float d = sqrtf(d2min);
    const float t = d <= hL ? 1.f : (reach - d) / (reach - hL);  // 1 at h_L, 0 at 1.5 h_L
    K.posh[i] = Vec4{pi.x, pi.y, pi.z, hH + (hL - hH) * t};
  }
};

// The density pass packs aux itself; this pass packs it again after a blending scheme's
// after_density hook that may change density and pressure (BlendingScheme::changes_density).
SPH_HD SPH_INLINE Vec4 pack_aux(float rho, float p, float gnorm) { return Vec4{rho, p / (rho * rho), gnorm, p}; }
struct PackAuxPass {
  ParticleView P;
  const float* gnorm;
  NeighborPack K;
  SPH_HD void operator()(int i) const { K.aux[i] = pack_aux(P.rho[i], P.p[i], gnorm[i]); }
};

// Scalar kernel-gradient normalisation, the trace of Bonet and Lok's (1999) correction
// matrix: F_i = 1/3 sum_j V_j (x_i - x_j) . (-grad W_ij), which is 1 for a continuum
// and about 0.56 for a settled fluid with the spiky kernel at h = 2 dx. Pressure forces
// are divided by it (symmetrically per pair, so momentum is still conserved); without
// it the fluid settles at a pressure profile 1.8 times rho g d (docs/physics.md).
SPH_HD SPH_INLINE float clamp_norm(float f) { return f < 0.25f ? 0.25f : (f > 4.f ? 4.f : f); }

// Team pass (Exec::for_each_team_dev): gather() sums over the rows of neighbour cells
// that this lane owns, finish() runs once per particle on the team's total.
// kList (performance.neighbor_list): kListSlots also writes each lane's neighbours into
// the NeighborPack list for the force pass, kListRowBits their row bits (one lane).
template <int kList>
struct DensityPassT {
  ParticleView P;
  GridView grids[2];
  BoundaryView bnd;
  SphConsts C;
  float* gnorm;  // out: 1 / F_i (gradient normalisation), or 1 when disabled
  NeighborPack K;  // posh and velw (PackPass) are read, aux written
  using Acc = TeamAcc<3>;  // density, F_i * 3, neighbour count (including i)
  static constexpr bool kDensityTeam = true;  // its own launch bounds (SPH_DENSITY_MIN_BLOCKS)
  SPH_HD void gather(int i, RowSplit& rows, Acc& acc) const {
    if constexpr (kList == kListRowBits) {  // single-scale, one lane (WorldImpl::m_row_bits)
      RowBitsWriter wr{K.bits, i};
      gather_with(i, rows, acc, [&](Vec3 x, float h, auto&& body) {
        grids[0].for_each_candidate_rows(x, fluid_search_radius(C, 0, x, h), [&](uint32_t j, int row, uint32_t o) {
          if (body(j, load4(K.posh, j), [&] { return load_w(K.velw, j); })) wr.add(row, o);
        });
      });
      wr.finish();
    } else {
      gather_with(i, rows, acc, [&](Vec3 x, float h, auto&& body) {
        for_each_fluid_near(grids, C, x, h, rows, K.posh, [&](uint32_t j) {
          body(j, load4(K.posh, j), [&] { return load_w(K.velw, j); });
        });
      });
    }
  }
  // gather() with the fluid candidates from fluid(x, hi, body): body(j, posh_j, mass) for
  // every candidate j in the search's order, mass() giving Lambda_j m_j (StagedDensityPass
  // passes them from shared memory); body returns whether j is a neighbour.
  template <class Fluid>
  SPH_HD SPH_INLINE void gather_with(int i, RowSplit& rows, Acc& acc, const Fluid& fluid) const {
    Vec3 xi = P.pos[i];
    const float hi = load4(K.posh, i).w;  // P.h[i], or the "gather" support (GatherSupportPass)
    float rho = 0.f, tr = 0.f;
    int nb = 0;
    fluid(xi, hi, [&](uint32_t j, const Vec4& pj, const auto& mass) {
      Vec3 d = xi - xyz(pj);
      float r2 = length2(d);
      float hj = pj.w;
      float hm = hi > hj ? hi : hj;
      if (r2 < hm * hm) {
        float mj = mass();  // Lambda_j m_j (Eq. 8)
        rho += mj * w_density_sum(r2, hi, hj, C.density_kernel);  // Eq. 4, 6, 8 (gather: own support)
        if (C.grad_correction && r2 > 0.f)
          tr -= mj * dot(d, grad_pressure_avg(d, sqrtf(r2), hi, hj, C.density_kernel));
        if constexpr (kList == kListSlots) {
          if (nb < list_per_lane(K, rows)) K.list[list_slot(K, nb, rows, i)] = j;
        }
        ++nb;
        return true;
      }
      return false;
    });
    if constexpr (kList == kListSlots) {
      const int per_lane = list_per_lane(K, rows);
      if (nb < per_lane) K.list[list_slot(K, nb, rows, i)] = kListEnd;
      else if (nb > per_lane && per_lane > 0) K.list[list_slot(K, 0, rows, i)] = kListOverflow;
    }
    // Akinci et al. 2012, Eq. 6: boundary particles add rho0 * psi_b * W (a fine particle
    // with a larger "gather" support keeps the fine wall sampling, which resolves it).
    const BoundaryLevel& B = bnd.level[P.level[i]];
    const float psi = B.psi;
    float trb = 0.f;
    const Vec3* bpos = B.pos;
    if (B.may_be_near(xi)) {
      B.grid.for_each_near(xi, hi, rows, [bpos](uint32_t b) { return bpos[b]; }, [&](uint32_t b) {
        Vec3 d = xi - B.pos[b];
        float r2 = length2(d);
        if (r2 < hi * hi) {
          rho += C.rho0 * psi * w_density(r2, hi, C.density_kernel);
          if (C.grad_correction && r2 > 0.f) trb -= psi * dot(d, grad_pressure(d, sqrtf(r2), hi, C.density_kernel));
        }
      });
    }
    acc.v[0] = rho;
    acc.v[1] = tr / C.rho0 + trb;
    acc.v[2] = float(nb);
  }
  SPH_HD void finish(int i, const Acc& acc) const {
    const float gn = C.grad_correction ? 1.f / clamp_norm(acc.v[1] / 3.f) : 1.f;
    gnorm[i] = gn;
    // A particle inserted this step (Lambda = 0) with no weighted neighbour yet has no
    // density; the floor keeps p / rho^2 finite (its pressure is zero there anyway).
    float rho = acc.v[0] > 1e-3f * C.rho0 ? acc.v[0] : 1e-3f * C.rho0;
    const float p = tait_pressure(rho, C.rho0, C.B, C.gamma);
    P.rho[i] = rho;
    P.p[i] = p;
    K.aux[i] = pack_aux(rho, p, gn);  // what the forces read of a neighbour
    P.nbrs[i] = int(acc.v[2] + 0.5f) - 1;  // without the particle itself
  }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit rows;
    gather(i, rows, a);
    finish(i, a);
  }
};

using DensityPass = DensityPassT<kListOff>;

// The density pass over tiles with a staged search (core/neighbors/staged.h,
// performance.staged_search; Exec::for_each_tile_dev): single-scale worlds, one thread
// per particle. A staged tile's particles read their fluid candidates' packed position
// and weight from the window; the boundary, and tiles whose window does not fit, search
// global memory. The same candidates in the same order: the sums of DensityPassT bit for
// bit (the neighbour list too).
template <int kList>
struct StagedDensityPass {
  DensityPassT<kList> d;
  StagedWindow<1, 1> win;  // posh; Lambda m
  static constexpr int kTile = kStagedTile;
  static constexpr int kPhases = StagedWindow<1, 1>::kPhases;
  SPH_HD void stage(int ph, int p0, int t, int n, unsigned char* sm) const {
    const DensityPassT<kList>& D = d;
    win.stage(
        ph, p0, t, n, sm, D.grids[0],
        [&D](int i, Int3& lo, Int3& hi) {
          const Vec3 x = D.P.pos[i];
          D.grids[0].walk_box(x, fluid_search_radius(D.C, 0, x, load4(D.K.posh, i).w), lo, hi);
        },
        [&D](uint32_t j, Vec4* v, float* s) {
          v[0] = load4(D.K.posh, j);
          s[0] = load_w(D.K.velw, j);
        });
  }
  SPH_HD void compute(int i, int /*t*/, unsigned char* sm) const {
    typename DensityPassT<kList>::Acc a{};
    RowSplit rows;
    if (win.ok(sm)) {
      const Vec4* sp = win.vec(sm, 0);
      const float* sw = win.scal(sm, 0);
      d.gather_with(i, rows, a, [&](Vec3 x, float h, auto&& body) {
        win.walk(sm, d.grids[0], x, fluid_search_radius(d.C, 0, x, h),
                 [&](uint32_t j, int q) { body(j, sp[q], [&] { return sw[q]; }); });
      });
    } else {
      d.gather(i, rows, a);
    }
    d.finish(i, a);
  }
};

// kList (performance.neighbor_list): each lane's fluid neighbours come from the list the
// density pass's lane wrote (the same j in the same order, so the same sums bit for bit)
// where they fitted in its slots (kListSlots) or in its row bits (kListRowBits);
// otherwise, and for the boundary, the search.
template <int kList>
struct ForcesPassT {
  ParticleView P;
  GridView grids[2];
  BoundaryView bnd;
  SphConsts C;
  Vec3* acc;
  const float* gnorm;
  NeighborPack K;  // posh, velw (PackPass) and aux (PackAuxPass) are read
  using Acc = TeamAcc<3>;  // acceleration
  static constexpr bool kForcesTeam = true;  // its own launch bounds (SPH_FORCES_MIN_BLOCKS)
  SPH_HD void gather(int i, RowSplit& rows, Acc& out) const {
    Vec3 xi = P.pos[i], vi = P.vel[i];
    float hi = load4(K.posh, i).w, rhoi = P.rho[i], pi = P.p[i];  // hi as in DensityPass
    float pri = pi / (rhoi * rhoi);
    const float gni = gnorm[i];
    // One accumulator for the three pair terms (fewer registers: the forces kernel is
    // bound by latency at the occupancy its registers allow, bench/RESULTS.md).
    const float visc_i = C.mu / rhoi;
    Vec3 a{};
    auto pair = [&](uint32_t j) {
      const Vec4 pj = load4(K.posh, j);
      Vec3 d = xi - xyz(pj);
      float r2 = length2(d);
      float hj = pj.w;
      float hm = hi > hj ? hi : hj;
      // !(r2 < hm^2), not r2 >= hm^2: the density pass's test, so that a NaN distance is
      // skipped by both passes and the neighbour list sees the pairs the search sees.
      if (!(r2 < hm * hm) || r2 <= 0.f) return;
      const Vec4 vj = load4(K.velw, j), aj = load4(K.aux, j);
      float r = sqrtf(r2);
      float rhoj = aj.x;
      float wj = vj.w;  // Lambda_j m_j (Eq. 8)
      Vec3 gw = grad_pressure_avg(d, r, hi, hj, C.density_kernel);
      float pij = pri + aj.y;  // p_i / rho_i^2 + p_j / rho_j^2
      Vec3 vij = vi - xyz(vj);
      if (C.av_alpha > 0.f) {  // Monaghan 1992 artificial viscosity (approaching pairs)
        float vx = dot(vij, d);
        if (vx < 0.f) {
          float hbar = 0.5f * (hi + hj);
          float mu_ij = hbar * vx / (r2 + 0.01f * hbar * hbar);
          pij += -C.av_alpha * C.c0 * mu_ij / (0.5f * (rhoi + rhoj));
        }
      }
      a -= gw * (wj * pij * 0.5f * (gni + aj.z));                   // Eqs. 2, 6, 8
      a -= vij * (visc_i * wj / rhoj * lap_visc_avg(r, hi, hj));     // Eq. 3
      if (C.cohesion > 0.f) {
        float kij = 2.f * C.rho0 / (rhoi + rhoj);  // Akinci 2013 correction
        a -= d * (C.cohesion * wj * kij * c_cohesion_avg(r, hi, hj) / r);
      }
    };
    bool listed = false;
    if constexpr (kList == kListRowBits) {
      Int3 lo, hi3;
      grids[0].walk_box(xi, fluid_search_radius(C, 0, xi, hi), lo, hi3);
      listed = for_each_row_bit(K.bits, i, grids[0], lo, pair);
    }
    if constexpr (kList == kListSlots) {
      const int per_lane = list_per_lane(K, rows);
      if (per_lane > 0 && K.list[list_slot(K, 0, rows, i)] != kListOverflow) {
        for (int k = 0; k < per_lane; ++k) {
          const uint32_t j = K.list[list_slot(K, k, rows, i)];
          if (j == kListEnd) break;
          pair(j);
        }
        listed = true;
      }
    }
    if (!listed) for_each_fluid_near(grids, C, xi, hi, rows, K.posh, pair);
    // Gravity once per particle, by lane 0.
    if (rows.lane == 0) a += C.g;
    // Akinci et al. 2012, Eq. 10: boundary pressure force; wall friction as Eq. 3
    // with the boundary volume in place of m_j / rho_j (wall velocity zero).
    const BoundaryLevel& B = bnd.level[P.level[i]];
    const float psi = B.psi;
    Vec3 ab{};
    float visc_b = 0.f;
    const Vec3* bpos = B.pos;
    if (B.may_be_near(xi)) {
      B.grid.for_each_near(xi, hi, rows, [bpos](uint32_t b) { return bpos[b]; }, [&](uint32_t b) {
        Vec3 d = xi - B.pos[b];
        float r2 = length2(d);
        if (r2 >= hi * hi || r2 <= 0.f) return;
        float r = sqrtf(r2);
        // Exactly the derivative of the boundary's density term (the spiky kernel is the
        // density kernel), so the wall does no net work over a compression cycle.
        ab -= grad_pressure(d, r, hi, C.density_kernel) * (C.rho0 * psi * pri * gni);
        visc_b += psi * lap_visc(r, hi);
      });
    }
    a += ab - vi * (C.mu / rhoi * visc_b);
    out.v[0] = a.x;
    out.v[1] = a.y;
    out.v[2] = a.z;
  }
  SPH_HD void finish(int i, const Acc& a) const { acc[i] = Vec3{a.v[0], a.v[1], a.v[2]}; }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit rows;
    gather(i, rows, a);
    finish(i, a);
  }
};

using ForcesPass = ForcesPassT<kListOff>;

// Symplectic Euler (velocity first), the Eq. 10 velocity limit, and the Eq. 7 blend update.
// Multi-rate time stepping (adaptivity.multi_rate): the phase of a step in its pair.
enum RatePhase : int {
  kRateSingle = 0,  // every particle advances by dt
  kRateFirst = 1,   // slow particles: kick 2 dt, drift dt; the others: one dt
  kRateSecond = 2,  // slow particles: drift dt on the first step's velocity; the others: one dt
};
// A slow particle of a multi-rate pair: level 0 in state default. Both steps of a pair
// classify alike (only integration changes states, and a level-0 particle leaves the
// insert state on a second step only: IntegratePass); splits and merges, which change
// states too, run on first steps after the integration, and their particles are
// classified anew from the next step on.
SPH_HD SPH_INLINE bool rate_slow(int8_t level, int8_t state) { return level == 0 && state == kStateDefault; }

struct IntegratePass {
  ParticleView P;
  const Vec3* acc;
  SphConsts C;
  float delta_lambda;
  int rate = kRateSingle;  // RatePhase
  SPH_HD void operator()(int i) const { apply(i, acc[i]); }
  // Integrates particle i with acceleration a (ForcesIntegratePass passes it directly).
  // Semi-implicit Euler; with multi-rate the slow particles' step of 2 dt is split into a
  // kick of 2 dt and two drifts of dt, so that every position is at the same time after
  // every step (Verlet-style splitting, as in multiple-time-step integrators).
  SPH_HD void apply(int i, Vec3 a) const {
    const bool slow = rate != kRateSingle && rate_slow(P.level[i], P.state[i]);
    if (slow && rate == kRateSecond) {  // drift only: no force was summed for it
      Vec3 v = P.vel[i];
      Vec3 x = P.pos[i] + v * C.dt;
      collide(C.solids, x, v);
      P.vel[i] = v;
      P.pos[i] = x;
      return;
    }
    const float kick = slow ? 2.f * C.dt : C.dt;
    Vec3 v = P.vel[i] + a * kick;
    if (C.vel_alpha > 0.f) {
      float vmax = C.vel_alpha * P.h[i] / kick;  // Eq. 9 (with the particle's own step)
      float s = length(v);
      if (s > vmax) v *= vmax / s;               // Eq. 10
    }
    Vec3 x = P.pos[i] + v * C.dt;
    collide(C.solids, x, v);
    P.vel[i] = v;
    P.pos[i] = x;
    int8_t s = P.state[i];
    if (s == kStateInsert) {
      float b = P.blend[i] + delta_lambda;
      if (b >= 1.f - 1e-6f) {
        b = 1.f;
        // A level-0 particle turns slow on a second step only, after both halves of a pair.
        if (!(rate == kRateFirst && P.level[i] == 0)) P.state[i] = kStateDefault;
      }
      P.blend[i] = b;
    } else if (s == kStateDelete) {
      float b = P.blend[i] - delta_lambda;
      // Multi-rate: a particle is removed (Lambda 0) on a second step only, so that the
      // sort of the next step, a first one, drops it; a second step that keeps the sort
      // then never holds a removed particle. On a first step it keeps its Lambda instead.
      if (b <= 1e-6f) b = rate == kRateFirst ? P.blend[i] : 0.f;
      P.blend[i] = b;
    }
  }
};

// The forces pass with the integration of each particle at its end (performance.
// fuse_integrate): the acceleration stays in registers instead of a round trip through
// memory and a second launch. Safe because the forces read neighbours only through the
// packed arrays (K.posh, K.velw, K.aux), which this pass does not write, and a particle's
// own position and velocity only in its own gather, before its finish. Used on steps
// without a split/merge decision and without a blending on_step() hook, which run
// between the two; the arithmetic is that of ForcesPass then IntegratePass.
// performance.heavy_lanes: the particles whose level-1 search widens beyond h_H next to
// level-1 particles (for_each_fluid_candidate): coarse particles in a level-0 cell that
// SphConsts::level1_near marks, and with "gather" the fine ones there too. In the paper's
// split_merge at t = 0.6 s (CPU run) 4,083 of 31,868 coarse particles have fine
// neighbours (25 on average, up to 161, on top of about 29 coarse ones) and visit the
// level-1 grid's 125 cells besides their own 27: about twice the neighbours of the
// others, and more candidates. When a small scene is about one wave of the GPU, the warps
// that hold such particles set the kernel's time. With heavy_lanes they get a launch of their own
// with more lanes per particle (HeavyListPass, OverList) and the first launch skips them
// (SkipListed). Each particle is still summed by one team in a fixed lane order: the
// results depend on the lanes, never on the list's order.
struct CrossingTest {
  const uint8_t* near = nullptr;  // SphConsts::level1_near (nullptr: single scale)
  GridGeom g0;
  float h1 = 0.f;     // level_h[1]
  float reach = 0.f;  // SphConsts::gather_reach
  SPH_HD SPH_INLINE bool operator()(Vec4 posh) const {
    if (!near) return false;
    const float r = posh.w > reach ? posh.w : reach;
    if (!(r > h1)) return false;
    const Int3 c = g0.cell_of(xyz(posh));
    return near[g0.linear(c.x, c.y, c.z)] != 0;
  }
};
// Appends the particles that CrossingTest picks to a list (zeroed count first; the list's
// order follows the atomics and does not matter).
struct HeavyListPass {
  const Vec4* posh;
  CrossingTest test;
  int* list;
  int* count;
  SPH_HD void operator()(int i) const {
    if (test(load4(posh, i))) list[atomic_add_i(count, 1)] = i;
  }
};
// A team pass over every particle but those CrossingTest picks.
template <class F>
struct SkipListed {
  F f;
  const Vec4* posh;
  CrossingTest test;
  using Acc = typename F::Acc;
  using Wrapped = F;  // its launch bounds (team_min_blocks, core/exec/cuda_exec.cuh)
  SPH_HD void gather(int i, RowSplit& rows, Acc& acc) const {
    if (!test(load4(posh, i))) f.gather(i, rows, acc);
  }
  SPH_HD void finish(int i, const Acc& a) const {
    if (!test(load4(posh, i))) f.finish(i, a);
  }
};
// A team pass over the particles of a list.
template <class F>
struct OverList {
  F f;
  const int* list;
  using Acc = typename F::Acc;
  using Wrapped = F;  // its launch bounds (team_min_blocks)
  SPH_HD void gather(int t, RowSplit& rows, Acc& acc) const { f.gather(list[t], rows, acc); }
  SPH_HD void finish(int t, const Acc& a) const { f.finish(list[t], a); }
};

template <class Forces>
struct ForcesIntegratePassT {
  Forces forces;
  IntegratePass integ;
  using Acc = typename Forces::Acc;
  static constexpr bool kForcesTeam = true;  // the force pass's launch bounds
  SPH_HD void gather(int i, RowSplit& rows, Acc& acc) const { forces.gather(i, rows, acc); }
  SPH_HD void finish(int i, const Acc& a) const { integ.apply(i, Vec3{a.v[0], a.v[1], a.v[2]}); }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit rows;
    gather(i, rows, a);
    finish(i, a);
  }
};

using ForcesIntegratePass = ForcesIntegratePassT<ForcesPass>;

// The second step of a multi-rate pair after a sort (adaptivity.multi_rate; the others
// run over FastListPass's list): a team pass that sums only the particles that are not
// slow (rate_slow). With kDrift (the fused force and integration pass) a slow particle's
// finish drifts it (IntegratePass, kRateSecond);
// otherwise it is left alone (its density, pressure and neighbour list stay those of the
// first step; the separate IntegratePass drifts it).
template <class F, bool kDrift>
struct FastOnly {
  F f;
  using Acc = typename F::Acc;
  using Wrapped = F;  // its launch bounds (team_min_blocks, core/exec/cuda_exec.cuh)
  SPH_HD SPH_INLINE bool slow(int i) const { return rate_slow(f_view().level[i], f_view().state[i]); }
  SPH_HD void gather(int i, RowSplit& rows, Acc& acc) const {
    if (!slow(i)) f.gather(i, rows, acc);
  }
  SPH_HD void finish(int i, const Acc& a) const {
    if (!slow(i))
      f.finish(i, a);
    else if constexpr (kDrift)
      f.integ.apply(i, Vec3{0.f, 0.f, 0.f});
  }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit rows;
    gather(i, rows, a);
    finish(i, a);
  }

 private:
  SPH_HD SPH_INLINE const ParticleView& f_view() const {
    if constexpr (kDrift)
      return f.integ.P;
    else
      return f.P;
  }
};

// The second step of a multi-rate pair (adaptivity.multi_rate): lists the particles that
// are not slow (rate_slow) for the density and force passes, which then run over the list
// (OverList) with lanes of their own, and with `drift` (the fused force and integration
// pass, which the slow particles skip) drifts the slow ones (IntegratePass, kRateSecond).
// Safe after the pack: the passes read neighbours through the packed arrays only. The
// list's order follows the atomics: each particle is summed by one team in a fixed lane
// order, so results do not depend on it.
struct FastListPass {
  IntegratePass integ;  // its view, and the drift
  int* list;
  int* count;
  bool drift;
  SPH_HD void operator()(int i) const {
    if (!rate_slow(integ.P.level[i], integ.P.state[i]))
      list[atomic_add_i(count, 1)] = i;
    else if (drift)
      integ.apply(i, Vec3{0.f, 0.f, 0.f});
  }
};

}  // namespace sph
