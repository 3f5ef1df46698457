// Splitting and merging (Sections 4.2.2, 4.2.3, 5.1 and 5.2 of the paper), as functors
// run by Exec on either backend. Allocation of new particles is by an exclusive scan of
// per-particle flags (deterministic indices and ids); merge candidates are counted per
// grid cell with integer atomics into the three per-cell arrays of Fig. 3.
#pragma once
#include <cstdint>

#include "core/base/atomic.h"
#include "core/particles/fields.h"
#include "core/physics/sph_passes.h"

namespace sph {

// Device-side counters (one int array).
enum Counter : int {
  C_TOTAL = 0,     // particles in the buffer: live + appended this step
  C_LIVE = 1,      // live particles after the last sort
  C_NSPLIT = 2,    // split requests this step (scan total)
  C_NMERGE = 3,    // merges this step (scan total)
  C_OVERFLOW = 4,  // set when a split or merge did not fit into the capacity
  C_SPLITS = 5,    // cumulative splits (parents) since the start
  C_MERGES = 6,    // cumulative merges (new low-resolution particles)
  C_GROUP = 7,     // particles of the first group this step (performance.team_groups)
  kNumCounters = 8
};

// The slot of request i's new particles: `per` of them per request after the live count
// (eight children for a split, one new low-resolution particle for a merge), or -1 where
// they do not fit into the capacity. 64-bit: the live count plus the slots of the
// requests before i may pass 2^31 before the capacity test.
SPH_HD SPH_INLINE int append_slot(const int* counters, const int* offsets, int i, int per, int capacity) {
  const int64_t at = int64_t(counters[C_TOTAL]) + int64_t(per) * offsets[i];
  return at + per > capacity ? -1 : int(at);
}

// Where SplitPass puts the children of a parent at x (Eq. 11 / Fig. 2, and the wall
// margin below): the cube's centre first, moved out of walls and obstacles whole, then
// child k at the centre +-offset per axis, each moved out on its own (the corners of a
// cylinder). SplitFlagPass's clearance test places them the same way.
SPH_HD SPH_INLINE Vec3 split_cube_centre(const SolidSet& solids, Vec3 x, float offset, float wall_margin) {
  if (wall_margin > 0.f) {  // the cube first, whole, so that siblings stay 2 offset apart
    Vec3 v0{};
    collide(solids, x, v0, offset + wall_margin);
  }
  return x;
}
SPH_HD SPH_INLINE Vec3 split_child_position(const SolidSet& solids, Vec3 centre, int k, float offset,
                                            float wall_margin) {
  Vec3 xc = centre + Vec3{(k & 1) ? offset : -offset, (k & 2) ? offset : -offset, (k & 4) ? offset : -offset};
  if (wall_margin > 0.f) {
    Vec3 vc{};
    collide(solids, xc, vc, wall_margin);
  }
  return xc;
}

// Hysteresis (adaptivity.hysteresis_steps) works both ways: children merge no sooner
// than that many steps after their split (MergeCountPass), and a low-resolution particle
// made by a merge splits no sooner than that many steps after the merge. Particles of the
// initial state (born 0; a merge needs default children, so none is born at step 0) split
// at once.
//
// adaptivity.split_clearance (35th session; 0, the default, is off): a parent splits only
// where none of its eight children would land closer than `clearance` to another level-0
// particle; otherwise it waits for a later decision. The cfl_simplified scheme's density
// spikes (docs/physics.md, "Children next to coarse neighbours") were children placed
// 4-8 mm from a coarse neighbour that sat nearer their parent than the lattice spacing:
// with the mean support of a mixed pair that neighbour's 8 m_H counted near the kernel's
// peak. The children are placed as SplitPass places them (split_child_position, walls
// included) and tested against the level-0 grid of this step's sort (positions have moved
// one step since: the walk reaches `slack` further). Mass and momentum are untouched: a
// parent splits whole or not at all.
struct SplitFlagPass {
  ParticleView P;
  const int8_t* decision;
  int* flags;
  const int* counters;
  int step = 0, hysteresis = 0;
  GridView coarse{};        // level-0 grid (used when clearance > 0)
  float offset = 0.f;       // the children's offset per axis (m)
  float clearance = 0.f;    // least distance of a child from another level-0 particle (m)
  SolidSet solids{};        // as SplitPass's
  float wall_margin = 0.f;
  SPH_HD void operator()(int i) const {
    int live = counters[C_LIVE];
    const bool settled = hysteresis == 0 || P.born[i] == 0 || step - P.born[i] >= hysteresis;
    int f = (i < live && P.level[i] == 0 && P.state[i] == kStateDefault && decision[i] == kDecideSplit && settled)
                ? 1
                : 0;
    if (f && clearance > 0.f) f = children_clear(i) ? 1 : 0;
    flags[i] = f;
  }
  SPH_HD bool children_clear(int i) const {
    const Vec3 centre = split_cube_centre(solids, P.pos[i], offset, wall_margin);
    Vec3 xc[8];
    for (int k = 0; k < 8; ++k) xc[k] = split_child_position(solids, centre, k, offset, wall_margin);
    const float c2 = clearance * clearance;
    const float slack = offset;
    // Every child lies within sqrt(3) offset of the centre, which the walls moved by at
    // most offset + wall_margin (a corner of a cylinder a little further on its own).
    const float reach = 1.7320508f * offset + (offset + wall_margin) + clearance + slack;
    bool clear = true;
    coarse.for_each_candidate(P.pos[i], reach, [&](uint32_t j) {
      if (!clear || int(j) == i || P.level[j] != 0) return;
      const Vec3 xj = P.pos[j];
      for (int k = 0; k < 8; ++k)
        if (length2(xj - xc[k]) < c2) clear = false;
    });
    return clear;
  }
};

// Eq. 11 / Fig. 2: eight children on an axis-aligned cube around the parent, offset
// +-offset per axis (default dx_L / 4: the children then sit on the fine lattice),
// velocity inherited, Lambda = 0 and state insert; the parent goes to state delete.
// Where a child would lie closer than wall_margin to a wall or obstacle (a parent that
// had settled nearer the wall than the offset), the cube is moved out until it does not
// (then each child on its own, for the corners of a cylinder). wall_margin defaults to
// dx_L / 4, as far as the fine lattice puts fine particles from a wall; a child placed on
// the wall would see the fine wall sampling at distance zero and start with hundreds of
// kPa (docs/physics.md, "Children next to walls"). Mass and momentum are unchanged.
struct SplitPass {
  ParticleView P;
  const int* flags;
  const int* offsets;
  int* counters;
  int64_t* next_id;  // ids of the children: next_id + 8 * offset + k
  int capacity;
  float offset;      // metres per axis
  int step;
  SolidSet solids;
  float wall_margin;  // metres (0: children may touch walls)
  SPH_HD void operator()(int i) const {
    if (!flags[i]) return;
    const int base = append_slot(counters, offsets, i, 8, capacity);
    if (base < 0) {
      counters[C_OVERFLOW] = 1;
      return;
    }
    const Vec3 x = split_cube_centre(solids, P.pos[i], offset, wall_margin);
    float m = P.mass[i] * 0.125f, h = P.h[i] * 0.5f;
    for (int k = 0; k < 8; ++k) {
      int c = base + k;
      P.pos[c] = split_child_position(solids, x, k, offset, wall_margin);
      P.mass[c] = m;
      P.h[c] = h;
      P.level[c] = 1;
      P.state[c] = kStateInsert;
      P.blend[c] = 0.f;
      P.id[c] = *next_id + 8 * int64_t(offsets[i]) + k;
      P.born[c] = step;
    }
    P.state[i] = kStateDelete;
  }
};

// Copies a Copy-policy field from each split parent to its eight children (or zeroes a
// Zero-policy field), for every registered field of the given element size.
template <int B>
struct SplitCopyField {
  unsigned char* data;
  const int* flags;
  const int* offsets;
  const int* counters;
  int capacity;
  bool zero;
  SPH_HD void operator()(int i) const {
    if (!flags[i]) return;
    const int base = append_slot(counters, offsets, i, 8, capacity);
    if (base < 0) return;
    for (int k = 0; k < 8; ++k)
      for (int b = 0; b < B; ++b) data[size_t(base + k) * B + b] = zero ? 0 : data[size_t(i) * B + b];
  }
};

// Advances the append cursor by the children that fitted (a prefix of the requests).
struct SplitCommit {
  int* counters;
  int64_t* next_id;
  int capacity;
  SPH_HD void operator()(int) const {
    int req = counters[C_NSPLIT];
    int room = (capacity - counters[C_TOTAL]) / 8;
    int made = req < room ? req : room;
    counters[C_TOTAL] += 8 * made;
    counters[C_SPLITS] += made;
    *next_id += 8 * int64_t(req);
  }
};

// Fig. 3, step (1): count the eligible high-resolution particles per merge cell, record
// which octants of the cell they occupy, and elect the lowest index as the cell owner.
// Merge cells are the level-1 grid cells (size h_H = dx_L = (8 V_H)^(1/3)).
// numParticles packs both per-cell tallies into one word, so that Fig. 3's three arrays
// are all there is: the count in bits 8 and up (atomic add of 256, which never carries
// into the low byte) and the occupied octants in bits 0-7 (atomic or, which touches only
// the low byte). A cell merges when its word is exactly kMergeCellFull.
constexpr int kMergeCountShift = 8;
constexpr int kMergeCellFull = (8 << kMergeCountShift) | 0xff;  // eight particles, every octant
struct MergeCountPass {
  ParticleView P;
  const int8_t* decision;
  const uint32_t* keys;  // sorted cell keys (cell of each particle at the last sort)
  GridGeom geom;         // level-1 grid
  int* num_particles;  // count << kMergeCountShift | octant mask, per cell
  int* cell_owner;
  int8_t* eligible;  // out per particle: 1 if counted
  const int* counters;
  int step, hysteresis;
  SPH_HD void operator()(int i) const {
    int8_t e = 0;
    if (i < counters[C_LIVE] && P.level[i] == 1 && P.state[i] == kStateDefault && decision[i] == kDecideMerge &&
        step - P.born[i] >= hysteresis) {
      uint32_t cell = keys[i] - geom.key_offset;
      Vec3 x = P.pos[i];
      int cz = int(cell / (uint32_t(geom.nx) * uint32_t(geom.ny)));
      int rem = int(cell - uint32_t(cz) * uint32_t(geom.nx) * uint32_t(geom.ny));
      int cy = rem / geom.nx, cx = rem - cy * geom.nx;
      float hx = geom.origin.x + (cx + 0.5f) * geom.cell, hy = geom.origin.y + (cy + 0.5f) * geom.cell,
            hz = geom.origin.z + (cz + 0.5f) * geom.cell;
      int oct = (x.x >= hx ? 1 : 0) | (x.y >= hy ? 2 : 0) | (x.z >= hz ? 4 : 0);
      atomic_add_i(&num_particles[cell], 1 << kMergeCountShift);
      atomic_or_i(&num_particles[cell], 1 << oct);
      atomic_min_i(&cell_owner[cell], i);
      e = 1;
    }
    eligible[i] = e;
  }
};

// Fig. 2 (b) versus (c): a cell merges only with exactly eight eligible particles, one in
// each octant. The owner raises a flag; a scan of the flags allocates the new indices.
struct MergeOwnerFlagPass {
  const int8_t* eligible;
  const uint32_t* keys;
  GridGeom geom;
  const int* num_particles;
  const int* cell_owner;
  int* flags;
  SPH_HD void operator()(int i) const {
    int f = 0;
    if (eligible[i]) {
      uint32_t cell = keys[i] - geom.key_offset;
      f = (cell_owner[cell] == i && num_particles[cell] == kMergeCellFull) ? 1 : 0;
    }
    flags[i] = f;
  }
};

// Fig. 3, steps (2) and (3): the owner creates the low-resolution particle at its index
// (newLowID), with the average position and the mass-weighted velocity of the eight.
struct MergeInitPass {
  ParticleView P;
  const int* flags;
  const int* offsets;
  const int8_t* eligible;
  const uint32_t* keys;
  const uint32_t* start;
  const uint32_t* end;
  GridGeom geom;
  int* new_low_id;
  int* counters;
  int64_t* next_id;
  int capacity;
  float h_low;
  int step;
  SPH_HD void operator()(int i) const {
    if (!flags[i]) return;
    const int idx = append_slot(counters, offsets, i, 1, capacity);
    if (idx < 0) {
      counters[C_OVERFLOW] = 1;
      return;
    }
    uint32_t key = keys[i];
    Vec3 xs{}, mv{};
    float ms = 0.f, rho = 0.f, p = 0.f;
    int n = 0;
    for (uint32_t j = start[key]; j < end[key]; ++j) {
      if (!eligible[j]) continue;
      float m = P.mass[j];
      xs += P.pos[j];
      mv += P.vel[j] * m;
      ms += m;
      rho += P.rho[j];
      p += P.p[j];
      ++n;
    }
    P.pos[idx] = xs / float(n);
    P.vel[idx] = mv / ms;
    P.mass[idx] = ms;
    P.h[idx] = h_low;
    P.rho[idx] = rho / float(n);
    P.p[idx] = p / float(n);
    P.level[idx] = 0;
    P.state[idx] = kStateInsert;
    P.blend[idx] = 0.f;
    P.id[idx] = *next_id + offsets[i];
    P.born[idx] = step;
    P.surface[idx] = 0;
    P.energy[idx] = 0.f;
    P.nbrs[idx] = 0;
    new_low_id[key - geom.key_offset] = idx;
  }
};

// A registered (non-core) field of the new low-resolution particle: the mean of the
// eight for Average-policy float fields, zero for Zero policy, the owner's value
// otherwise. Runs before MergeInitPass (which then overwrites nothing of these).
template <int B>
struct MergeFieldPass {
  unsigned char* data;
  const int* flags;
  const int* offsets;
  const int8_t* eligible;
  const uint32_t* keys;
  const uint32_t* start;
  const uint32_t* end;
  const int* counters;
  int capacity;
  int mode;  // 0 zero, 1 average (float), 2 owner's value
  SPH_HD void operator()(int i) const {
    if (!flags[i]) return;
    const int idx = append_slot(counters, offsets, i, 1, capacity);
    if (idx < 0) return;
    unsigned char* dst = data + size_t(idx) * B;
    if (mode == 0) {
      for (int b = 0; b < B; ++b) dst[b] = 0;
    } else if (mode == 1 && B == 4) {
      float sum = 0.f;
      int n = 0;
      uint32_t key = keys[i];
      for (uint32_t j = start[key]; j < end[key]; ++j)
        if (eligible[j]) {
          float v;
          unsigned char* pv = reinterpret_cast<unsigned char*>(&v);
          for (int b = 0; b < 4; ++b) pv[b] = data[size_t(j) * 4 + b];
          sum += v;
          ++n;
        }
      float m = n ? sum / float(n) : 0.f;
      unsigned char* pm = reinterpret_cast<unsigned char*>(&m);
      for (int b = 0; b < 4; ++b) dst[b] = pm[b];
    } else {
      for (int b = 0; b < B; ++b) dst[b] = data[size_t(i) * B + b];
    }
  }
};

// The eight merged particles go to state delete (they fade out over 1/dLambda steps).
struct MergeMarkPass {
  ParticleView P;
  const int8_t* eligible;
  const uint32_t* keys;
  GridGeom geom;
  const int* new_low_id;
  SPH_HD void operator()(int i) const {
    if (eligible[i] && new_low_id[keys[i] - geom.key_offset] >= 0) P.state[i] = kStateDelete;
  }
};

struct MergeCommit {
  int* counters;
  int64_t* next_id;
  int capacity;
  SPH_HD void operator()(int) const {
    int req = counters[C_NMERGE];
    int room = capacity - counters[C_TOTAL];
    int made = req < room ? req : room;
    counters[C_TOTAL] += made;
    counters[C_MERGES] += made;
    *next_id += int64_t(req);
  }
};

}  // namespace sph
