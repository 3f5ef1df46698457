// Uniform grids for neighbour search (Green 2008, "CUDA particles"): particles are
// sorted by cell key; each grid keeps [start, end) ranges of its cells in the sorted
// order. Both particle scales share one sort: keys of level-1 particles are offset by
// the cell count of the level-0 grid, so each level's grid covers a contiguous slice.
#pragma once
#include <cstdint>

#include "core/base/vec.h"

namespace sph {

constexpr uint32_t kEmptyCell = 0xffffffffu;

struct GridGeom {
  Vec3 origin;      // lower corner (m)
  float cell = 0;   // cell size (m)
  float inv_cell = 0;
  int nx = 0, ny = 0, nz = 0;
  uint32_t key_offset = 0;  // first key of this grid in the shared key space

  SPH_HD SPH_INLINE uint32_t ncells() const { return uint32_t(nx) * uint32_t(ny) * uint32_t(nz); }
  // floor(t) clamped to [0, n) in float, before the conversion: float-to-int of +-inf or of
  // values beyond 2^31 differs between the backends (x86 gives INT_MIN, CUDA saturates), so
  // a particle that ran off would land in different cells on each. NaN goes to 0.
  SPH_HD SPH_INLINE static int cell_index(float t, int n) {
    t = floorf(t);
    return t >= 0.f ? (t < float(n - 1) ? int(t) : n - 1) : 0;
  }
  // Cell coordinates, clamped so that particles outside the grid land in border cells
  // (the neighbour loop still tests exact distances, so results stay correct).
  SPH_HD SPH_INLINE Int3 cell_of(Vec3 x) const {
    Int3 c;
    c.x = cell_index((x.x - origin.x) * inv_cell, nx);
    c.y = cell_index((x.y - origin.y) * inv_cell, ny);
    c.z = cell_index((x.z - origin.z) * inv_cell, nz);
    return c;
  }
  SPH_HD SPH_INLINE uint32_t linear(int cx, int cy, int cz) const {
    return (uint32_t(cz) * uint32_t(ny) + uint32_t(cy)) * uint32_t(nx) + uint32_t(cx);
  }
  SPH_HD SPH_INLINE uint32_t key_of(Vec3 x) const {
    Int3 c = cell_of(x);
    return key_offset + linear(c.x, c.y, c.z);
  }
};

// Shares one particle's candidates among the T lanes of a team (threads of one warp):
// in every row of cells, lane l takes the candidates s + l, s + l + T, ... of the row's
// range [s, e). Consecutive lanes read consecutive particles, so the loads of a team
// (and of the neighbouring particles in the warp, which scan the same rows) stay
// coalesced, and every lane gets about 1/T of the candidates of every row. One lane
// (the default) takes every candidate in order. Where the grid's lanes_take_rows is set
// (performance.lane_split = "rows"), the rows of the walk's box are dealt out before
// culling: lane l takes rows l, l + T, ... (in the walk's order), culls them and takes
// every candidate of what is left of them, in order. Rows of a few candidates (cells of
// h / 2) then cost each lane a T-th of the rows' culling and range loads, and the lanes'
// candidate loops run side by side over whole rows instead of a T-th of every row.
struct RowSplit {
  int lane = 0, mask = 0;  // mask = T - 1 (T is a power of two)
};

// Read-only view of one grid's cell ranges (indices into the sorted particle order).
struct GridView {
  GridGeom g;
  const uint32_t* start = nullptr;  // indexed by key (shared key space)
  const uint32_t* end = nullptr;
  // Optional dense offsets (an exclusive scan of the cell counts, one entry per key plus
  // one): cell k holds [off[k], off[k+1]). With them a row of cells is one range read
  // with two loads, however many cells it spans; without them, start/end are walked.
  const uint32_t* off = nullptr;
  // performance.lane_split = "rows" (RowSplit): the lanes of a team take whole rows.
  bool lanes_take_rows = false;

  // Calls f(j) for every particle j in the cells overlapping the cube [x-r, x+r].
  // With r <= cell this is the classic 27-cell loop; larger r visits more cells.
  template <class F>
  SPH_HD SPH_INLINE void for_each_candidate(Vec3 x, float r, F&& f) const {
    RowSplit all;
    for_each_candidate(x, r, all, f);
  }
  // The same, visiting only this lane's share of the candidates (see RowSplit).
  //
  // Rows of cells are culled against the sphere of radius r (slightly inflated, so that
  // rounding never drops a candidate within r): a row whose nearest point is farther
  // than r is skipped, and a row's x range shrinks to the chord of the sphere. Only
  // candidates beyond r are dropped, which contribute nothing: results are unchanged.
  template <class F>
  SPH_HD SPH_INLINE void for_each_candidate(Vec3 x, float r, RowSplit& rows, F&& f) const {
    if (lanes_take_rows && rows.mask != 0) {
      // The box's rows, in the walk's order, dealt out before culling: lane l takes rows
      // l, l + T, ..., culls them itself and visits what is left of them, whole. The
      // team's lanes step through their rows side by side.
      // Row k of the box is (lo.y + k % ny, lo.z + k / ny); a lane steps k by T as (dy, dz)
      // with a carry, so no division per row. The culling is next_row's (row_chord).
      const RowWalk w = row_walk(x, r);
      const int ny = w.hi.y - w.lo.y + 1, step = rows.mask + 1;
      const int sy = step % ny, sz = step / ny;
      int cy = w.lo.y + rows.lane % ny, cz = w.lo.z + rows.lane / ny;
      for (; cz <= w.hi.z; cy += sy, cz += sz) {
        if (cy > w.hi.y) {
          cy -= ny;
          if (++cz > w.hi.z) break;
        }
        const float z0 = g.origin.z + float(cz) * g.cell;
        const float dz = x.z < z0 ? z0 - x.z : (x.z > z0 + g.cell ? x.z - z0 - g.cell : 0.f);
        int xl, xh;
        if (!row_chord(w, cy, cz, dz, xl, xh)) continue;
        uint32_t s, e;
        if (!row_range(g.key_offset + g.linear(xl, cy, cz), g.key_offset + g.linear(xh, cy, cz), s, e)) continue;
        SPH_UNROLL_CANDIDATES
        for (uint32_t j = s; j < e; ++j) f(j);
      }
      return;
    }
    walk(x, r, [&](uint32_t s, uint32_t e) { visit_row(s, e, rows, f); });
  }
  // Calls visit(cy, cz, xl, xh) for every row of cells that for_each_candidate visits, in
  // the same order: the cells xl..xh of row (cy, cz) of this grid (a staged search,
  // core/neighbors/staged.h, looks their candidates up in a block's copy of the grid).
  template <class V>
  SPH_HD SPH_INLINE void for_each_row(Vec3 x, float r, V&& visit) const {
    RowWalk w = row_walk(x, r);
    uint32_t k0, k1;
    while (next_row(w, k0, k1)) visit(w.row_y, w.row_z, w.row_xl, w.row_xh);
  }
  // One lane's for_each_candidate (the same candidates in the same order) that also
  // names where each candidate lies in the walk box of for_each_candidate(x, r):
  // f(j, row, o) with row = (cy - lo.y) + kRowBitsSpan (cz - lo.z), the row of cells
  // (cy, cz) of the box [lo, hi] (walk_box), and o = j - (the first candidate of the row's
  // whole box range lo.x..hi.x), so that j = row_base(lo, row) + o. row is kRowBitsRows
  // (none) where the box has more than kRowBitsSpan rows along y or z. Needs the dense
  // offsets (off). The neighbour row bits (performance.neighbor_list = "row_bits",
  // core/physics/sph_passes.h) record (row, o) for the force pass.
  static constexpr int kRowBitsSpan = 5;
  static constexpr int kRowBitsRows = kRowBitsSpan * kRowBitsSpan;
  template <class F>
  SPH_HD SPH_INLINE void for_each_candidate_rows(Vec3 x, float r, F&& f) const {
    RowWalk w = row_walk(x, r);
    const bool fits = w.hi.y - w.lo.y < kRowBitsSpan && w.hi.z - w.lo.z < kRowBitsSpan;
    uint32_t k0, k1;
    // The row next_row returned last: its candidates [s, e), the first candidate b of its
    // whole box range and its row number. (Most rows keep the box's whole x range: their
    // first candidate is s.)
    struct Row {
      uint32_t s = 0u, e = 0u, b = 0u;
      int row = 0;
    };
    const auto load_row = [&]() {
      Row c;
      c.s = off[k0];
      c.e = off[k1 + 1];
      c.b = w.row_xl == w.lo.x ? c.s : off[g.key_offset + g.linear(w.lo.x, w.row_y, w.row_z)];
      c.row = fits ? (w.row_y - w.lo.y) + kRowBitsSpan * (w.row_z - w.lo.z) : kRowBitsRows;
      return c;
    };
#if SPH_ROW_PREFETCH == 1
    // As walk's: the next row's offsets are loaded before this row's candidates are
    // visited (the same rows in the same order).
    Row c;
    bool have = next_row(w, k0, k1);
    if (have) c = load_row();
    while (have) {
      Row n;
      const bool more = next_row(w, k0, k1);
      if (more) n = load_row();
      for (uint32_t j = c.s; j < c.e; ++j) f(j, c.row, j - c.b);
      c = n;
      have = more;
    }
#else
    while (next_row(w, k0, k1)) {
      const Row c = load_row();
#if SPH_ROW_PREFETCH == 2
      prefetch_next_row(k0, k1);
#endif
      for (uint32_t j = c.s; j < c.e; ++j) f(j, c.row, j - c.b);
    }
#endif
  }
  // The first candidate of row `row` of the walk box whose lower corner is lo (see
  // for_each_candidate_rows).
  SPH_HD SPH_INLINE uint32_t row_base(Int3 lo, int row) const {
    const int ry = row % kRowBitsSpan, rz = row / kRowBitsSpan;
    return off[g.key_offset + g.linear(lo.x, lo.y + ry, lo.z + rz)];
  }
  // The cells [lo, hi] that bound every row for_each_candidate(x, r) visits.
  SPH_HD SPH_INLINE void walk_box(Vec3 x, float r, Int3& lo, Int3& hi) const {
    const RowWalk w = row_walk(x, r);
    lo = w.lo;
    hi = w.hi;
  }
  // The same candidates, but f(j) is called only for those with |x - pos(j)|^2 below the
  // search radius (slightly inflated): every candidate within r, in the same order, so a
  // body that tests its own (smaller or equal) radius sums exactly what it would sum over
  // for_each_candidate. pos(j) gives candidate j's position. A lane first tests up to 32
  // of its candidates of a row and keeps the hits as bits, then runs the body for each
  // hit: the body's instructions then run at the hits of the busiest lane of the warp,
  // not at every candidate where any lane hits (SPH_PRETEST, core/base/macros.h; 0, the
  // default, is for_each_candidate).
  template <class Pos, class F>
  SPH_HD SPH_INLINE void for_each_near(Vec3 x, float r, RowSplit& rows, const Pos& pos, F&& f) const {
#if SPH_PRETEST != 0
    if (lanes_take_rows && rows.mask != 0) {  // (no pretest with whole rows per lane)
      for_each_candidate(x, r, rows, f);
      return;
    }
#endif
#if SPH_PRETEST == 2
    // Queued: a lane keeps its hits (candidates within the search radius) in a queue of
    // SPH_QUEUE entries across rows and runs the body for them in a burst, at the end of a
    // row where a lane of the warp holds half a queue (a warp vote), when its own queue
    // is full, and at the end. The body then runs at the hits of the fullest lane of the
    // bursts, with rows of a few candidates each (cells of h / 2) no longer bounding the
    // burst as they bound the per-row pretest (1). The same pairs in the same order.
    const float rr2 = inflated2(r);
    uint32_t q[SPH_QUEUE];
    int n = 0;
    const auto drain = [&]() {
      for (int k = 0; k < n; ++k) f(q[k]);
      n = 0;
    };
    const uint32_t step = uint32_t(rows.mask) + 1u;
    walk(x, r, [&](uint32_t s, uint32_t e) {
      for (uint32_t j = s + uint32_t(rows.lane); j < e; j += step) {
        if (length2(x - pos(j)) < rr2) {
          if (n == SPH_QUEUE) drain();
          q[n++] = j;
        }
      }
      if (warp_any(2 * n >= SPH_QUEUE)) drain();
    });
    drain();
#elif SPH_PRETEST
    const float rr2 = inflated2(r);
    walk(x, r, [&](uint32_t s, uint32_t e) { visit_row_near(s, e, rows, x, rr2, pos, f); });
#else
    (void)pos;
    for_each_candidate(x, r, rows, f);
#endif
  }

 private:
  // Calls visit(s, e) with the candidate range [s, e) of every row of cells of the cube
  // [x - r, x + r] that the sphere of radius r reaches (see for_each_candidate).
  template <class V>
  SPH_HD SPH_INLINE void walk(Vec3 x, float r, V&& visit) const {
    RowWalk w = row_walk(x, r);
    uint32_t k0, k1;
    if (!off) {  // (row_range's loop written out, as in d6f6260: see next_row)
      while (next_row(w, k0, k1)) {
        uint32_t s = kEmptyCell, e = 0;
        for (uint32_t k = k0; k <= k1; ++k) {
          uint32_t ks = start[k];
          if (ks != kEmptyCell) {
            if (s == kEmptyCell) s = ks;
            e = end[k];
          }
        }
        if (s != kEmptyCell) visit(s, e);
      }
      return;
    }
#if SPH_ROW_PREFETCH == 1
    // The offsets of the next row are loaded before this row's candidates are visited,
    // so that their latency overlaps the candidates' instead of adding to it (the same
    // rows in the same order: results are unchanged).
    bool have = next_row(w, k0, k1);
    uint32_t s = have ? off[k0] : 0u, e = have ? off[k1 + 1] : 0u;
    while (have) {
      uint32_t n0, n1, ns = 0u, ne = 0u;
      const bool more = next_row(w, n0, n1);
      if (more) {
        ns = off[n0];
        ne = off[n1 + 1];
      }
      visit(s, e);
      s = ns;
      e = ne;
      have = more;
    }
#elif SPH_ROW_PREFETCH == 2
    while (next_row(w, k0, k1)) {
      const uint32_t s = off[k0], e = off[k1 + 1];
      prefetch_next_row(k0, k1);
      visit(s, e);
    }
#else
    while (next_row(w, k0, k1)) visit(off[k0], off[k1 + 1]);
#endif
  }
#if SPH_ROW_PREFETCH == 2
  // The offsets of the next row of this z slab (keys k0 + nx .. k1 + 1 + nx, clamped into
  // this grid's keys) prefetched into L1 before the row k0..k1's candidates are visited:
  // no registers are held for them, and the next row's loads then mostly hit L1.
  SPH_HD SPH_INLINE void prefetch_next_row(uint32_t k0, uint32_t k1) const {
    const uint32_t last = g.key_offset + g.ncells();
    const uint32_t p0 = k0 + uint32_t(g.nx), p1 = k1 + 1u + uint32_t(g.nx);
    prefetch_l1(off + (p0 < last ? p0 : last));
    prefetch_l1(off + (p1 < last ? p1 : last));
  }
#endif
  // The candidate range [s, e) of the cells k0..k1 of one row (false: all empty): two
  // loads with the dense offsets, else the cells' start/end walked.
  SPH_HD SPH_INLINE bool row_range(uint32_t k0, uint32_t k1, uint32_t& s, uint32_t& e) const {
    if (off) {
      s = off[k0];
      e = off[k1 + 1];
      return s < e;
    }
    s = kEmptyCell;
    e = 0;
    for (uint32_t k = k0; k <= k1; ++k) {
      const uint32_t ks = start[k];
      if (ks != kEmptyCell) {
        if (s == kEmptyCell) s = ks;
        e = end[k];
      }
    }
    return s != kEmptyCell;
  }
  // The rows of cells (cy, cz) of the cube [x - r, x + r], walked in key order.
  struct RowWalk {
    Vec3 x;
    float rr2;
    Int3 lo, hi;
    int cy, cz;
    int row_y = 0, row_z = 0, row_xl = 0, row_xh = 0;  // the row next_row returned last
  };
  // r^2 slightly inflated, so that rounding never drops a candidate within r.
  SPH_HD SPH_INLINE static float inflated2(float r) {
    const float rr = r * 1.0001f + 1e-7f;
    return rr * rr;
  }
  SPH_HD SPH_INLINE RowWalk row_walk(Vec3 x, float r) const {
    RowWalk w;
    w.x = x;
    w.rr2 = inflated2(r);
    w.lo = g.cell_of(Vec3{x.x - r, x.y - r, x.z - r});
    w.hi = g.cell_of(Vec3{x.x + r, x.y + r, x.z + r});
    w.cy = w.lo.y;
    w.cz = w.lo.z;
    return w;
  }
  // Advances to the next row that is not culled; its cells along x are contiguous in key
  // space, [k0, k1]. False when no row is left.
  // Codegen hazard: with the culling in a helper of another shape (row_keys, 7d4e56d to
  // ae8509a) the same rows came
  // out and the CPU timed the same, but the one-lane PTX differed in its branch layout and
  // high_res's density pass took 1.23 instead of 0.33 ms/step on an H200 (the 4M column's
  // 2.48 against 1.74 ms; bench/RESULTS.md, 33rd session). With row_chord the 27 one-lane
  // kernels have the PTX shape of d6f6260's, whose next_row had the culling inline, and
  // high_res is back at 0.5150 ms/step on an H100 (35th session): check the shape with
  // bench/ptx_of.sh and bench/ptx_diff.py when touching either.
  // tests/test_neighbors.cpp checks both walks against brute force.
  SPH_HD SPH_INLINE bool next_row(RowWalk& w, uint32_t& k0, uint32_t& k1) const {
    const Vec3 x = w.x;
    for (; w.cz <= w.hi.z; ++w.cz, w.cy = w.lo.y) {
      const float z0 = g.origin.z + float(w.cz) * g.cell;
      const float dz = x.z < z0 ? z0 - x.z : (x.z > z0 + g.cell ? x.z - z0 - g.cell : 0.f);
      for (; w.cy <= w.hi.y; ++w.cy) {
        const int cy = w.cy, cz = w.cz;
        int xl, xh;
        if (!row_chord(w, cy, cz, dz, xl, xh)) continue;
        k0 = g.key_offset + g.linear(xl, cy, cz);
        k1 = g.key_offset + g.linear(xh, cy, cz);
        w.row_y = cy;
        w.row_z = cz;
        w.row_xl = xl;
        w.row_xh = xh;
        ++w.cy;  // resume after this row
        return true;
      }
    }
    return false;
  }
  // Row (cy, cz) of walk w, dz its distance from x along z: false where the sphere misses
  // it, else its cells xl..xh (the chord, or the box's whole x range at the grid's border).
  // Shared by next_row and the rows path of for_each_candidate. Its shape (an early return at
  // the border) is the one whose PTX was checked (see next_row); row_keys branched around
  // the chord and made the keys too, and which of the two differences cost is not known.
  SPH_HD SPH_INLINE bool row_chord(const RowWalk& w, int cy, int cz, float dz, int& xl, int& xh) const {
    const Vec3 x = w.x;
    const float y0 = g.origin.y + float(cy) * g.cell;
    const float dy = x.y < y0 ? y0 - x.y : (x.y > y0 + g.cell ? x.y - y0 - g.cell : 0.f);
    const float d2 = dy * dy + dz * dz;
    // Border cells also hold the (clamped) particles beyond the grid: never cull there.
    const bool border = cy == 0 || cz == 0 || cy == g.ny - 1 || cz == g.nz - 1;
    xl = w.lo.x;
    xh = w.hi.x;
    if (border) return true;
    if (d2 > w.rr2) return false;
    const float rx = sqrtf(w.rr2 - d2);
    xl = g.cell_index((x.x - rx - g.origin.x) * g.inv_cell, g.nx);
    xh = g.cell_index((x.x + rx - g.origin.x) * g.inv_cell, g.nx);
    if (xl < w.lo.x) xl = w.lo.x;
    if (xh > w.hi.x) xh = w.hi.x;
    if (xl == 0) xl = w.lo.x;  // border cells along x: keep the full range
    if (xh == g.nx - 1) xh = w.hi.x;
    return true;
  }
  SPH_HD SPH_INLINE static void prefetch_l1(const uint32_t* p) {
#if defined(__CUDA_ARCH__)
    asm volatile("prefetch.global.L1 [%0];" ::"l"(__cvta_generic_to_global(p)));
#else
    __builtin_prefetch(p);
#endif
  }
  template <class F>
  SPH_HD SPH_INLINE static void visit_row(uint32_t s, uint32_t e, const RowSplit& rows, F& f) {
    SPH_UNROLL_CANDIDATES
    for (uint32_t j = s + uint32_t(rows.lane); j < e; j += uint32_t(rows.mask) + 1u) f(j);
  }
  // This lane's candidates of [s, e) (as visit_row), 32 at a time: the distances first,
  // the hits as bits, then f for each hit in candidate order.
  template <class Pos, class F>
  SPH_HD SPH_INLINE static void visit_row_near(uint32_t s, uint32_t e, const RowSplit& rows, Vec3 x, float rr2,
                                               const Pos& pos, F& f) {
    const uint32_t step = uint32_t(rows.mask) + 1u;
    for (uint32_t j0 = s + uint32_t(rows.lane); j0 < e; j0 += 32u * step) {
      uint32_t hits = 0u;
      SPH_UNROLL_CANDIDATES
      for (uint32_t k = 0; k < 32u; ++k) {
        const uint32_t j = j0 + k * step;
        if (j >= e) break;
        if (length2(x - pos(j)) < rr2) hits |= 1u << k;
      }
      while (hits) {
        const uint32_t k = lowest_bit(hits);
        hits &= hits - 1u;
        f(j0 + k * step);
      }
    }
  }
  // True where pred holds on any thread of the warp that is here with this one (the
  // threads of __activemask()); the thread's own pred on the CPU. Only a scheduling hint:
  // the callers are correct whatever it returns.
  SPH_HD SPH_INLINE static bool warp_any(bool pred) {
#if defined(__CUDA_ARCH__)
    return __any_sync(__activemask(), pred) != 0;
#else
    return pred;
#endif
  }

 public:
  SPH_HD SPH_INLINE static uint32_t lowest_bit(uint32_t v) {  // v != 0
#if defined(__CUDA_ARCH__)
    return uint32_t(__ffs(int(v)) - 1);
#else
    return uint32_t(__builtin_ctz(v));
#endif
  }
};

}  // namespace sph
