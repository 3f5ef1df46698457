// Probes: the numbers by which runs are compared with experiments (probes.csv).
// Exact definitions are in docs/probes.md.
#pragma once
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/io/output.h"

namespace sph {

// One value per probe (force probes give three: name_x, name_y, name_z).
std::vector<std::string> probe_columns(const SceneConfig& scene);
// object_forces: xyz per boundary object (tank = 0, obstacles 1.. in scene order).
std::vector<double> evaluate_probes(const SceneConfig& scene, const FrameSnapshot& f,
                                    const std::vector<double>& object_forces);

// The snapshot arrays the scene's probes read (SnapshotField bits of core/sim/world.h).
unsigned probe_fields(const SceneConfig& scene);

// Individual probes (exposed for tests).
double probe_front(const FrameSnapshot& f, int axis, int direction, double min_neighbors);
double probe_height(const SceneConfig& s, const FrameSnapshot& f, const Vec3d& point, double min_neighbors);
double probe_pressure(const FrameSnapshot& f, const Vec3d& point);

}  // namespace sph
