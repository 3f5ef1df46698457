// Staged neighbour search (performance.staged_search): a block of kStagedTile consecutive
// particles of the sorted order (a tile) copies the candidates of the cells around it
// (its window) and their cell offsets into shared memory once, and each particle then
// walks its rows of cells there instead of in global memory. In a uniform grid sorted by
// cell (Green 2008) the particles of a tile are neighbours of each other, so each
// candidate is loaded once per tile instead of once per particle that visits it, and a
// particle's walk, a chain of dependent loads (the row's offsets, then its candidates),
// waits on shared memory instead of L1/L2. Measured, it loses (off by default): high_res
// 16 % slower on an H200, and slower even early in the run, where most tiles stage: on
// Hopper L1 and shared memory are one array, and the walk is most likely bound by its
// instructions rather than its loads (bench/RESULTS.md, 26th session). It stays as an
// option for other cards and scenes.
//
// Window: the box of cells [lo, hi] that bounds the walks of all the tile's particles
// (GridView::walk_box), as rows (cy, cz) of cells lo.x..hi.x. A row of cells is a
// contiguous range of the sorted particles, so the window is at most kStagedMaxRows
// ranges. A tile whose window does not fit (more rows, cells or candidates than the
// capacity; e.g. a tile that straddles two z slabs of the fluid) is not staged: its
// particles search global memory as without staging. Either way every particle visits
// the same candidates in the same order as GridView::for_each_candidate, so the sums are
// the same bit for bit.
//
// The copy runs in phases separated by block barriers (Exec::for_each_tile_dev runs
// stage(phase, ...) for every thread of the tile, then the next phase); the CPU backend
// runs a tile's threads one after the other in each phase, with a buffer in place of
// shared memory.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/base/atomic.h"
#include "core/base/vec.h"
#include "core/neighbors/grid.h"

namespace sph {

constexpr int kStagedTile = 256;     // particles (threads) per tile
constexpr int kStagedMaxRows = 64;   // rows of cells in a window
constexpr int kStagedWarps = kStagedTile / 32;

struct StagedHeader {
  int lo[3], hi[3];  // the window's cells (the tile's walk boxes, reduced)
  int ok;            // 1: this tile is staged
  int ny;            // rows per z layer of the window
  int w;             // cells per row
  int nrows;         // rows of the window (the candidates staged: row_base[kStagedMaxRows])
  int pad[6];
};
static_assert(sizeof(StagedHeader) == 64, "StagedHeader is 64 bytes");

namespace detail {
// Reductions over a tile's threads into shared memory; every thread of the block calls
// them (threads without a particle pass the neutral value).
SPH_HD SPH_INLINE void tile_min(int* a, int v) {
#if defined(__CUDA_ARCH__)
#if __CUDA_ARCH__ >= 800
  v = __reduce_min_sync(0xffffffffu, v);
#else
  for (int o = 16; o > 0; o >>= 1) { const int u = __shfl_xor_sync(0xffffffffu, v, o); v = u < v ? u : v; }
#endif
  if ((threadIdx.x & 31u) == 0u) atomicMin(a, v);
#else
  if (v < *a) *a = v;
#endif
}
SPH_HD SPH_INLINE void tile_max(int* a, int v) {
#if defined(__CUDA_ARCH__)
#if __CUDA_ARCH__ >= 800
  v = __reduce_max_sync(0xffffffffu, v);
#else
  for (int o = 16; o > 0; o >>= 1) { const int u = __shfl_xor_sync(0xffffffffu, v, o); v = u > v ? u : v; }
#endif
  if ((threadIdx.x & 31u) == 0u) atomicMax(a, v);
#else
  if (v > *a) *a = v;
#endif
}
}  // namespace detail

// The shared-memory window of a tile with NV Vec4 and NS float values per candidate (what
// the pass reads of a neighbour). cap: candidates; cells: cell offsets (rows times cells
// per row plus one).
template <int NV, int NS>
struct StagedWindow {
  static constexpr int kPhases = 6;
  int cap = 0;    // at most 65535: window slots are 16 bits (staged_capacity <= 8192)
  int cells = 0;
  // Optional: tally[0] counts the staged tiles, tally[1] those that searched global memory.
  unsigned long long* tally = nullptr;

  // Shared memory per tile: the values, the cells' window indices (16 bits), the rows'
  // first particles and window bases, and the header.
  static size_t bytes_for(int cap, int cells) {
    return size_t(cap) * (16u * NV + 4u * NS) + (size_t(cells) * 2u + 3u) / 4u * 4u +
           size_t(kStagedMaxRows + 1) * 8u + sizeof(StagedHeader);
  }
  size_t bytes() const { return bytes_for(cap, cells); }

  SPH_HD SPH_INLINE Vec4* vec(unsigned char* sm, int k) const { return reinterpret_cast<Vec4*>(sm) + size_t(k) * cap; }
  SPH_HD SPH_INLINE float* scal(unsigned char* sm, int k) const {
    return reinterpret_cast<float*>(sm + size_t(cap) * 16u * NV) + size_t(k) * cap;
  }
  // Per cell of the window (row-major, w + 1 per row): where its first candidate is in
  // the window (the cell after a row's last gives the row's end).
  SPH_HD SPH_INLINE uint16_t* cell_q(unsigned char* sm) const {
    return reinterpret_cast<uint16_t*>(sm + size_t(cap) * (16u * NV + 4u * NS));
  }
  // Per row: its first particle in the sorted order, and its first slot in the window.
  SPH_HD SPH_INLINE uint32_t* row_first(unsigned char* sm) const {
    return reinterpret_cast<uint32_t*>(sm + size_t(cap) * (16u * NV + 4u * NS) + (size_t(cells) * 2u + 3u) / 4u * 4u);
  }
  SPH_HD SPH_INLINE int* row_base(unsigned char* sm) const {
    return reinterpret_cast<int*>(row_first(sm) + kStagedMaxRows + 1);
  }
  SPH_HD SPH_INLINE StagedHeader& head(unsigned char* sm) const {
    return *reinterpret_cast<StagedHeader*>(row_base(sm) + kStagedMaxRows + 1);
  }
  SPH_HD SPH_INLINE bool ok(unsigned char* sm) const { return head(sm).ok != 0; }

  // Phase `ph` of thread t of the tile that starts at particle p0 (n live particles).
  // box(i, lo, hi): the walk box of particle i (GridView::walk_box with its search
  // radius); fill(j, v, s): candidate j's values into v[NV] and s[NS].
  template <class Box, class Fill>
  SPH_HD void stage(int ph, int p0, int t, int n, unsigned char* sm, const GridView& g, const Box& box,
                    const Fill& fill) const {
    StagedHeader& H = head(sm);
    uint32_t* rf = row_first(sm);
    int* rb = row_base(sm);
    // The key of cell (lo.x + c, row) of the window.
    const auto key = [&](int row, int c) {
      return g.g.key_offset + g.g.linear(H.lo[0], H.lo[1] + row % H.ny, H.lo[2] + row / H.ny) + uint32_t(c);
    };
    switch (ph) {
      case 0:
        if (t == 0) {
          for (int a = 0; a < 3; ++a) {
            H.lo[a] = 1 << 30;
            H.hi[a] = -(1 << 30);
          }
          H.ok = 0;
        }
        return;
      case 1: {
        Int3 lo{1 << 30, 1 << 30, 1 << 30}, hi{-(1 << 30), -(1 << 30), -(1 << 30)};
        if (p0 + t < n) box(p0 + t, lo, hi);
        detail::tile_min(&H.lo[0], lo.x);
        detail::tile_min(&H.lo[1], lo.y);
        detail::tile_min(&H.lo[2], lo.z);
        detail::tile_max(&H.hi[0], hi.x);
        detail::tile_max(&H.hi[1], hi.y);
        detail::tile_max(&H.hi[2], hi.z);
        return;
      }
      case 2:
        if (t == 0) {
          const int ny = H.hi[1] - H.lo[1] + 1, nz = H.hi[2] - H.lo[2] + 1, w = H.hi[0] - H.lo[0] + 1;
          H.ny = ny;
          H.w = w;
          H.nrows = ny * nz;
          H.ok = ny > 0 && nz > 0 && w > 0 && ny * nz <= kStagedMaxRows &&
                 int64_t(ny) * nz * (w + 1) <= int64_t(cells);
        }
        return;
      case 3:  // each row's first particle and (in its base slot, for the scan) its length
        if (H.ok && t < H.nrows) {
          const uint32_t s = g.off[key(t, 0)];
          rf[t] = s;
          rb[t] = int(g.off[key(t, H.w)] - s);
        }
        return;
      case 4: {  // exclusive scan of the rows' lengths in place: each row's first slot
        // Only warp 0 (CUDA) or thread 0 (CPU) reads H.ok here, the one that writes it.
#if defined(__CUDA_ARCH__)
        if (t >= 32 || !H.ok) return;
        static_assert(kStagedMaxRows == 64, "the scan gives each of 32 lanes two rows");
        {
          const int a = 2 * t < H.nrows ? rb[2 * t] : 0, b = 2 * t + 1 < H.nrows ? rb[2 * t + 1] : 0;
          int s = a + b;
          for (int o = 1; o < 32; o <<= 1) {
            const int u = __shfl_up_sync(0xffffffffu, s, o);
            if (t >= o) s += u;
          }
          const int excl = s - a - b;
          rb[2 * t] = excl;
          rb[2 * t + 1] = excl + a;
          if (t == 31) {
            rb[kStagedMaxRows] = s;
            H.ok = s <= cap;
          }
        }
#else
        if (t != 0 || !H.ok) return;
        {
          int s = 0;
          for (int row = 0; row < kStagedMaxRows; ++row) {
            const int len = row < H.nrows ? rb[row] : 0;
            rb[row] = s;
            s += len;
          }
          rb[kStagedMaxRows] = s;
          H.ok = s <= cap;
        }
#endif
        return;
      }
      case 5: {  // the cells' window slots, and the candidates (one warp per row)
        if (t == 0 && tally) atomic_add_u64(tally + (H.ok ? 0 : 1), 1ull);
        if (!H.ok) return;
        const int stride = H.w + 1, m = H.nrows * stride;
        uint16_t* cq = cell_q(sm);
        for (int q = t; q < m; q += kStagedTile) {
          const int row = q / stride, c = q - row * stride;
          cq[q] = uint16_t(rb[row] + int(g.off[key(row, c)] - rf[row]));
        }
        const int lane = t & 31;
        for (int row = t / 32; row < H.nrows; row += kStagedWarps) {
          const uint32_t s = rf[row];
          const int len = rb[row + 1] - rb[row], b = rb[row];
          for (int q = lane; q < len; q += 32) {
            Vec4 v[NV];
            float sc[NS > 0 ? NS : 1];
            fill(s + uint32_t(q), v, sc);
            for (int k = 0; k < NV; ++k) vec(sm, k)[b + q] = v[k];
            for (int k = 0; k < NS; ++k) scal(sm, k)[b + q] = sc[k];
          }
        }
        return;
      }
      default:
        return;
    }
  }

  // Calls visit(j, q) for the candidates of for_each_candidate(x, r) in the same order:
  // j the candidate's index in the sorted order, q where the window holds its values.
  // Only for a particle of a staged tile (ok()).
  template <class V>
  SPH_HD SPH_INLINE void walk(unsigned char* sm, const GridView& g, Vec3 x, float r, V&& visit) const {
    const StagedHeader& H = head(sm);
    const uint16_t* cq = cell_q(sm);
    const uint32_t* rf = row_first(sm);
    const int* rb = row_base(sm);
    const int x0 = H.lo[0], y0 = H.lo[1], z0 = H.lo[2], ny = H.ny, stride = H.w + 1;
    g.for_each_row(x, r, [&](int cy, int cz, int xl, int xh) {
      const int row = (cz - z0) * ny + (cy - y0);
      const uint16_t* rq = cq + row * stride;
      const int s = rq[xl - x0], e = rq[xh + 1 - x0];
      const uint32_t d = rf[row] - uint32_t(rb[row]);  // sorted index = window slot + d
      SPH_UNROLL_CANDIDATES
      for (int q = s; q < e; ++q) visit(uint32_t(q) + d, q);
    });
  }
};

}  // namespace sph
