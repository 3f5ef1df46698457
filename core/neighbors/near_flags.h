// Occupancy near a static particle set (host code): BoundaryLevel::near
// (performance.boundary_skip, core/physics/sph_passes.h).
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/neighbors/grid.h"

namespace sph {

// For a grid g whose particles lie in the cells `keys` (g's key space): 1 in every cell
// within `reach` cells along each axis of an occupied one, 0 elsewhere. reach bounds how
// far from its own cell a search of radius up to rmax walks: GridView's walk box
// cell_of(x -+ r) lies within ceil(r / cell) cells of cell_of(x), and one more for
// rounding at a cell face. A search from a cell marked 0 would visit only empty cells.
inline std::vector<uint8_t> near_flags(const GridGeom& g, const std::vector<uint32_t>& keys, float rmax) {
  const int reach = int(std::ceil(double(rmax) / double(g.cell) - 1e-6)) + 1;
  std::vector<uint8_t> a(g.ncells(), 0), b(g.ncells(), 0);
  for (uint32_t k : keys) a[k - g.key_offset] = 1;
  const int n[3] = {g.nx, g.ny, g.nz};
  for (int axis = 0; axis < 3; ++axis) {  // separable dilation: a max filter per axis
    for (int z = 0; z < g.nz; ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          uint8_t v = 0;
          for (int d = -reach; d <= reach && !v; ++d) {
            int q[3] = {x, y, z};
            q[axis] += d;
            if (q[axis] < 0 || q[axis] >= n[axis]) continue;
            v = a[g.linear(q[0], q[1], q[2])];
          }
          b[g.linear(x, y, z)] = v;
        }
    a.swap(b);
  }
  return a;
}

}  // namespace sph
