#include "core/sim/probes.h"
#include "core/sim/world.h"

#include <cmath>
#include <limits>

#include "core/physics/kernels.h"

namespace sph {

std::vector<std::string> probe_columns(const SceneConfig& scene) {
  std::vector<std::string> cols;
  for (const auto& p : scene.probes) {
    if (p.type == ProbeType::Force) {
      for (const char* ax : {"_x", "_y", "_z"}) cols.push_back(p.name + ax);
    } else {
      cols.push_back(p.name);
    }
  }
  return cols;
}

// Leading edge: the largest direction * x[axis] over particles with at least
// min_neighbors neighbours (isolated spray droplets do not count), back in coordinates.
double probe_front(const FrameSnapshot& f, int axis, int direction, double min_neighbors) {
  double best = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < f.count(); ++i) {
    if (!f.neighbors.empty() && f.neighbors[i] < min_neighbors) continue;
    double v = direction * double(f.position[3 * i + axis]);
    if (v > best) best = v;
  }
  return std::isfinite(best) ? direction * best : std::nan("");
}

// Free-surface height above the tank floor on the vertical line through point: the
// highest non-spray particle whose horizontal distance to the line is below its own
// spacing (h / h_ratio), plus half that spacing (a resting lattice of height H gives H).
double probe_height(const SceneConfig& s, const FrameSnapshot& f, const Vec3d& point, double min_neighbors) {
  int up = s.up_axis, a0 = (up + 1) % 3, a1 = (up + 2) % 3;
  double best = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < f.count(); ++i) {
    if (!f.neighbors.empty() && f.neighbors[i] < min_neighbors) continue;
    double dx = f.position[3 * i + a0] - point[a0], dz = f.position[3 * i + a1] - point[a1];
    double sp = f.h[i] / s.h_ratio;
    if (dx * dx + dz * dz > sp * sp) continue;
    double top = f.position[3 * i + up] + 0.5 * sp;
    if (top > best) best = top;
  }
  return std::isfinite(best) ? best - s.domain_min[up] : 0.0;
}

// Shepard-normalised SPH interpolation of pressure at a point:
// p(x) = sum_j V_j p_j W(x - x_j, h_j) / sum_j V_j W(x - x_j, h_j), V_j = m_j / rho_j.
double probe_pressure(const FrameSnapshot& f, const Vec3d& point) {
  double num = 0, den = 0;
  for (size_t i = 0; i < f.count(); ++i) {
    double dx = f.position[3 * i] - point[0], dy = f.position[3 * i + 1] - point[1],
           dz = f.position[3 * i + 2] - point[2];
    double w = w_poly6(float(dx * dx + dy * dy + dz * dz), f.h[i]);
    if (w <= 0) continue;
    double v = f.mass[i] / f.density[i];
    num += v * f.pressure[i] * w;
    den += v * w;
  }
  return den > 0 ? num / den : 0.0;
}

unsigned probe_fields(const SceneConfig& scene) {
  unsigned m = 0;
  for (const auto& p : scene.probes) {
    switch (p.type) {
      case ProbeType::Front: m |= kSnapPosition | kSnapNeighbors; break;
      case ProbeType::Height: m |= kSnapPosition | kSnapNeighbors | kSnapH; break;
      case ProbeType::Pressure: m |= kSnapPosition | kSnapH | kSnapMass | kSnapDensity | kSnapPressure; break;
      case ProbeType::Force: break;  // World::object_forces()
    }
  }
  return m;
}

std::vector<double> evaluate_probes(const SceneConfig& scene, const FrameSnapshot& f,
                                    const std::vector<double>& object_forces) {
  std::vector<double> out;
  for (const auto& p : scene.probes) {
    switch (p.type) {
      case ProbeType::Front: out.push_back(probe_front(f, p.axis, p.direction, p.spray_min_neighbors)); break;
      case ProbeType::Height: out.push_back(probe_height(scene, f, p.point, p.spray_min_neighbors)); break;
      case ProbeType::Pressure: out.push_back(probe_pressure(f, p.point)); break;
      case ProbeType::Force: {
        size_t k = 0;
        for (size_t o = 0; o < scene.obstacles.size(); ++o)
          if (scene.obstacles[o].name == p.obstacle) k = o + 1;
        for (int a = 0; a < 3; ++a) out.push_back(3 * k + a < object_forces.size() ? object_forces[3 * k + a] : 0.0);
        break;
      }
    }
  }
  return out;
}

}  // namespace sph
