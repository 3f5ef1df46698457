// Initial conditions: fluid lattices, boundary particle sampling of the tank and the
// obstacles, and the lattice-calibrated particle mass.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/physics/kernels.h"
#include "core/sim/world.h"

namespace sph {

double lattice_mass(double rho0, double dx, double h, int kernel) {
  int n = int(std::ceil(h / dx)) + 1;
  double sum = 0.0;
  for (int z = -n; z <= n; ++z)
    for (int y = -n; y <= n; ++y)
      for (int x = -n; x <= n; ++x) {
        double r2 = dx * dx * double(x * x + y * y + z * z);
        sum += double(w_density(float(r2), float(h), kernel));
      }
  return rho0 / sum;
}

double wall_volume(double dx, double h, double db, int kernel) {
  // Fluid lattice of spacing dx filling y > 0 (first layer at dx/2), wall lattice of
  // spacing db filling y < 0 (first layer at db/2); the probe is the fluid particle at dx/2.
  const double m = lattice_mass(1.0, dx, h, kernel);
  int nf = int(std::ceil(h / dx)) + 1, nb = int(std::ceil(h / db)) + 1;
  double fluid = 0, wall = 0;
  for (int k = 0; k <= nf; ++k)
    for (int z = -nf; z <= nf; ++z)
      for (int x = -nf; x <= nf; ++x)
        fluid += m * double(w_density(float(dx * dx * (x * x + z * z + k * k)), float(h), kernel));
  for (int k = 0; k <= nb; ++k)
    for (int z = -nb; z <= nb; ++z)
      for (int x = -nb; x <= nb; ++x) {
        double y = 0.5 * dx + (k + 0.5) * db;
        wall += double(w_density(float(db * db * (x * x + z * z) + y * y), float(h), kernel));
      }
  return wall > 0 ? std::max(0.0, 1.0 - fluid) / wall : 0.0;
}

namespace {

bool inside_obstacle(const Obstacle& o, const double p[3], int up, double margin) {
  if (o.type == Obstacle::Type::Box) {
    for (int a = 0; a < 3; ++a)
      if (p[a] < o.min[a] - margin || p[a] > o.max[a] + margin) return false;
    return true;
  }
  int a0 = (up + 1) % 3, a1 = (up + 2) % 3;
  double dx = p[a0] - o.base[a0], dz = p[a1] - o.base[a1];
  if (p[up] < o.base[up] - margin || p[up] > o.base[up] + o.height + margin) return false;
  return dx * dx + dz * dz <= (o.radius + margin) * (o.radius + margin);
}

void push(std::vector<float>& v, const double p[3]) {
  v.push_back(float(p[0]));
  v.push_back(float(p[1]));
  v.push_back(float(p[2]));
}

// Tank: a shell of `layers` lattice layers of spacing db outside the domain box; the
// face at the top of the up axis is left open when open_top. The lattice points inside
// the domain form one box of indices [in_lo, in_hi] per axis, so a row of x that crosses
// it skips it in one jump: the cost is that of the shell, not of the volume it encloses.
struct TankLattice {
  double lo[3];
  int n[3], in_lo[3], in_hi[3];  // the inside range is empty when in_lo > in_hi
  double count() const {  // wall particles (doubles: a huge domain must not wrap)
    double all = 1, in = 1;
    for (int a = 0; a < 3; ++a) all *= n[a], in *= std::max(0, in_hi[a] - in_lo[a] + 1);
    return all - in;
  }
};
TankLattice tank_lattice(const SceneConfig& s, double db, int layers) {
  TankLattice t;
  for (int a = 0; a < 3; ++a) {
    t.lo[a] = s.domain_min[a] - layers * db;
    const double hi = s.domain_max[a] + (a == s.up_axis && s.open_top ? 0.0 : layers * db);
    t.n[a] = int(std::floor((hi - t.lo[a]) / db + 1e-6));
    // The same test as the point's below, on the same doubles (monotone in the index).
    auto inside = [&](int i) {
      const double p = t.lo[a] + (i + 0.5) * db;
      return p >= s.domain_min[a] && p <= s.domain_max[a];
    };
    int i0 = 0;
    while (i0 < t.n[a] && !inside(i0)) ++i0;
    int i1 = i0;
    while (i1 + 1 < t.n[a] && inside(i1 + 1)) ++i1;
    t.in_lo[a] = i0;
    t.in_hi[a] = i0 < t.n[a] ? i1 : i0 - 1;
  }
  return t;
}
void sample_tank(const TankLattice& t, double db, std::vector<float>& bpos, std::vector<int>& bobj) {
  auto in_axis = [&](int a, int i) { return i >= t.in_lo[a] && i <= t.in_hi[a]; };
  for (int k = 0; k < t.n[2]; ++k)
    for (int j = 0; j < t.n[1]; ++j) {
      const bool row_inside = in_axis(1, j) && in_axis(2, k);
      for (int i = 0; i < t.n[0]; ++i) {
        if (row_inside && in_axis(0, i)) {  // inside the tank: not a wall particle
          i = t.in_hi[0];
          continue;
        }
        double p[3] = {t.lo[0] + (i + 0.5) * db, t.lo[1] + (j + 0.5) * db, t.lo[2] + (k + 0.5) * db};
        push(bpos, p);
        bobj.push_back(0);
      }
    }
}

void sample_obstacle(const SceneConfig& s, const Obstacle& o, int id, double db, int layers, std::vector<float>& bpos,
                     std::vector<int>& bobj) {
  int up = s.up_axis;
  if (o.type == Obstacle::Type::Box) {
    int n[3];
    for (int a = 0; a < 3; ++a) n[a] = std::max(1, int(std::floor((o.max[a] - o.min[a]) / db + 1e-6)));
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j)
        for (int i = 0; i < n[0]; ++i) {
          int idx[3] = {i, j, k};
          bool shell = false;
          for (int a = 0; a < 3; ++a)
            if (idx[a] < layers || idx[a] >= n[a] - layers) shell = true;
          if (!shell) {  // the box's inside along this row: jump past it
            i = n[0] - layers - 1;
            continue;
          }
          double p[3];
          for (int a = 0; a < 3; ++a) {
            double step = (o.max[a] - o.min[a]) / n[a];
            p[a] = o.min[a] + (idx[a] + 0.5) * step;
          }
          push(bpos, p);
          bobj.push_back(id);
        }
    return;
  }
  // Vertical cylinder: rings of `layers` radii inside the surface, and a filled top cap.
  int a0 = (up + 1) % 3, a1 = (up + 2) % 3;
  int ny = std::max(1, int(std::floor(o.height / db + 1e-6)));
  for (int j = 0; j < ny; ++j) {
    double y = o.base[up] + (j + 0.5) * o.height / ny;
    bool cap = j >= ny - layers;
    for (int k = 0; k < layers || cap; ++k) {
      double r = o.radius - (k + 0.5) * db;
      if (r <= 0.25 * db) {
        double p[3];
        p[up] = y;
        p[a0] = o.base[a0];
        p[a1] = o.base[a1];
        push(bpos, p);
        bobj.push_back(id);
        break;
      }
      int m = std::max(3, int(std::lround(2.0 * kPi * r / db)));
      for (int q = 0; q < m; ++q) {
        double t = 2.0 * kPi * (q + 0.5 * (k % 2)) / m;
        double p[3];
        p[up] = y;
        p[a0] = o.base[a0] + r * std::cos(t);
        p[a1] = o.base[a1] + r * std::sin(t);
        push(bpos, p);
        bobj.push_back(id);
      }
    }
  }
}

}  // namespace

InitialState build_initial_state(const SceneConfig& s) {
  InitialState st;
  const double dx = s.spacing;
  st.h_low = float(s.h());
  st.mass_low = float(lattice_mass(s.rho0, dx, s.h(), s.density_kernel));
  for (const auto& b : s.fluids) {
    int n[3];
    for (int a = 0; a < 3; ++a) n[a] = int(std::floor((b.max[a] - b.min[a]) / dx + 1e-6));
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j)
        for (int i = 0; i < n[0]; ++i) {
          double p[3] = {b.min[0] + (i + 0.5) * dx, b.min[1] + (j + 0.5) * dx, b.min[2] + (k + 0.5) * dx};
          bool blocked = false;
          for (const auto& o : s.obstacles)
            if (inside_obstacle(o, p, s.up_axis, 0.5 * dx)) blocked = true;
          if (blocked) continue;
          push(st.pos, p);
          push(st.vel, b.velocity.data());
        }
  }
  if (st.pos.empty())
    throw ConfigError(s.file + ": the fluid blocks hold no particle at spacing " + std::to_string(dx) +
                      " m; enlarge [[fluid]] or lower resolution.spacing");
  st.object_names.push_back("tank");
  for (const auto& o : s.obstacles) st.object_names.push_back(o.name);
  // One boundary sampling per level, at that level's spacing, at least one support of
  // that level thick, so that a fluid particle next to a wall sees a full kernel of
  // fluid-plus-boundary volume.
  for (int l = 0; l < (s.adaptivity.enabled ? 2 : 1); ++l) {
    const double dx_l = l == 0 ? dx : 0.5 * dx, h_l = l == 0 ? s.h() : 0.5 * s.h();
    const double db = s.boundary_spacing_ratio * dx_l;
    const int layers = std::max(1, int(std::ceil(h_l / db - 1e-6)));
    const TankLattice tank = tank_lattice(s, db, layers);
    if (tank.count() > kMaxParticles)
      throw ConfigError(s.file + ": the tank walls would need " + std::to_string(std::llround(tank.count() / 1e6)) +
                        " million boundary particles at spacing " + std::to_string(db) +
                        " m (resolution.spacing times resolution.boundary_spacing_ratio" +
                        (l ? ", halved for the fine level" : "") +
                        "); the limit is " + max_particles_text() + ": shrink [domain], or raise resolution.spacing or "
                        "resolution.boundary_spacing_ratio");
    sample_tank(tank, db, st.bpos[l], st.bobject[l]);
    for (size_t k = 0; k < s.obstacles.size(); ++k)
      sample_obstacle(s, s.obstacles[k], int(k) + 1, db, layers, st.bpos[l], st.bobject[l]);
    // The obstacles' shells come on top of the tank's (each bounded by the domain, not
    // checked before they are sampled): the whole stays within the limit too.
    const double walls = double(st.bpos[l].size() / 3);
    if (walls > kMaxParticles)
      throw ConfigError(s.file + ": the tank walls and [[obstacle]] shells would need " +
                        std::to_string(std::llround(walls / 1e6)) +
                        " million boundary particles" + (l ? " at the fine level" : "") + "; the limit is " +
                        max_particles_text() + ": shrink the obstacles or [domain], or raise resolution.spacing or "
                        "resolution.boundary_spacing_ratio");
  }
  return st;
}

}  // namespace sph
