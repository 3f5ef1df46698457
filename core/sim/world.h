// The engine facade: one simulated world on one backend. Apps, benchmarks, tests and
// the C API talk to this; the backend-specific implementation is WorldImpl<Exec>
// (world_impl.h), compiled once per backend from the same source.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/io/output.h"
#include "core/sim/camera.h"
#include "core/sim/guards.h"
#include "core/sim/world_state.h"

namespace sph {

struct WorldStats {
  int64_t count = 0;             // live particles
  int64_t per_level[2] = {0, 0};
  int64_t per_state[3] = {0, 0, 0};  // default, insert, delete
  int64_t splits = 0, merges = 0;    // since the start
  double max_density_error = 0;  // max over particles of (rho - rho0)/rho0, compression only
  double mean_density_error = 0; // mean of |rho - rho0|/rho0 over particles with >= 75% of the
                                 // mean neighbour count (interior), see docs/physics.md
  double avg_neighbors = 0;
  double max_speed = 0;
};

struct PhaseTimes {  // accumulated wall milliseconds (only when timing is enabled)
  double keys_sort = 0, reorder = 0, cells = 0, density = 0, forces = 0, integrate = 0, adapt = 0;
  int64_t steps = 0;
};

// Arrays of a partial snapshot (World::snapshot(fields)); the id array is always there.
enum SnapshotField : unsigned {
  kSnapPosition = 1u << 0,
  kSnapVelocity = 1u << 1,
  kSnapDensity = 1u << 2,
  kSnapPressure = 1u << 3,
  kSnapMass = 1u << 4,
  kSnapH = 1u << 5,
  kSnapLevel = 1u << 6,
  kSnapNeighbors = 1u << 7,
  kSnapBlendState = 1u << 8,  // state and Lambda (adaptive worlds)
  kSnapAll = (1u << 9) - 1,
};

class World {
 public:
  virtual ~World() = default;
  // Builds particles, boundary and grids from the scene on the chosen backend.
  static std::unique_ptr<World> create(const SceneConfig& scene, Backend backend);

  virtual Backend backend() const = 0;
  virtual const SceneConfig& scene() const = 0;
  virtual void step() = 0;        // advance by scene.dt (asynchronous on the GPU)
  virtual void sync() = 0;        // wait for queued device work
  virtual double time() const = 0;
  virtual int64_t steps() const = 0;
  virtual size_t capacity() const = 0;
  virtual size_t device_bytes() const = 0;
  // device_bytes() by buffer name (particle fields by their field names), the order of
  // first allocation; the parts sum to device_bytes().
  virtual std::vector<std::pair<std::string, size_t>> device_bytes_by_buffer() const { return {}; }

  virtual FrameSnapshot snapshot() = 0;    // host copy of the live fluid particles
  // Only the arrays named by `fields` (SnapshotField bits; ids always): a probe that
  // reads positions need not download every array.
  virtual FrameSnapshot snapshot(unsigned fields) = 0;
  virtual StaticSnapshot boundary() = 0;   // boundary particles
  virtual WorldStats stats() = 0;          // synchronises
  // Force of the fluid on each boundary object (tank = 0, obstacles 1..), xyz per object (N).
  virtual std::vector<double> object_forces() = 0;

  // The camera the surface detector and renderers use: the scene's [camera] (keyframes
  // at the current time) until set_camera() overrides it; clear_camera() goes back.
  virtual CameraState camera() const = 0;
  virtual void set_camera(const CameraState& c) = 0;
  virtual void clear_camera() = 0;

  virtual void set_timing(bool on) = 0;    // per-phase timers (adds synchronisation)
  virtual PhaseTimes phase_times() const = 0;
  // Steps recorded into CUDA graphs and steps replayed from them (performance.cuda_graphs;
  // both 0 on the CPU backend).
  struct GraphCounts {
    int64_t recorded = 0, replayed = 0;
  };
  virtual GraphCounts graph_counts() const { return {}; }
  // Tiles of the staged density pass (performance.staged_search) since the world was
  // made: staged in shared memory, and searched in global memory because their cells did
  // not fit (performance.staged_capacity). Both 0 where the staged pass is off.
  struct StagedCounts {
    int64_t staged = 0, searched = 0;
  };
  virtual StagedCounts staged_counts() const { return {}; }
  // adaptivity.multi_rate: the skin per grid (m, level 0 and 1) that the last second step
  // which kept the first step's sort widened its searches by, as measured (the largest
  // move of a particle of that level since the sort), and the bound it stays under (2 alpha
  // h_l, Eq. 10; 0 where second steps sort; a move beyond it, a NaN or a runaway
  // particle, counts as the bound). All 0 without multi-rate.
  struct SubstepSkin {
    float measured[2] = {0.f, 0.f};
    float bound[2] = {0.f, 0.f};
  };
  virtual SubstepSkin substep_skin() const { return {}; }

  // --- embedding API (issue 6) ---
  // The particle arrays in the backend's memory (device memory on CUDA), for hosts that
  // render from them. Valid until the next step(); entries [0, *count) are in use, where
  // a particle with state == 2 (delete) and blend <= 0 is gone (is_removed()).
  struct DeviceArrays {
    const void* pos;    // float[3] per particle (sph::Vec3)
    const void* vel;    // float[3]
    const int8_t* level;
    const int64_t* id;
    const int8_t* state;
    const float* blend;
    const int* count;   // in the backend's memory
    int64_t capacity;
  };
  virtual DeviceArrays device_arrays() = 0;
  // Takes the keys that may change while the world runs from `s` (physics.gravity,
  // physics.viscosity, physics.artificial_viscosity, adaptivity.merge,
  // adaptivity.decide_interval, time.end); the C API validates s first.
  virtual void apply_live_parameters(const SceneConfig& s) = 0;

  // --- checkpoint state and guards (issue 9) ---
  // Host copy of the complete state (every registered field, counters, next id, step,
  // time, the grid ranges and gradient normalisation the next output reads); synchronises.
  virtual WorldState save_state() = 0;
  // Replaces the state with one saved by save_state() of a world built from the same
  // scene (throws ConfigError naming what does not match).
  virtual void restore_state(const WorldState& s) = 0;
  // One guard pass over the particles and an 8-byte read of its record (a sync on the GPU).
  virtual GuardTrip check_guards(const GuardLimits& g) = 0;
  // The same without waiting: queues a guard pass over the current state and returns
  // the result of the previous call's pass (offenders = 0 on the first call). The run
  // loop calls it after every step, so a trip is seen one step after it happened, with
  // no host synchronisation per step. flush_guards() returns a pending result.
  virtual GuardTrip check_guards_lagged(const GuardLimits& g) = 0;
  virtual GuardTrip flush_guards() = 0;
};

// Factory entry points per backend (world_cpu.cpp, world_cuda.cu).
std::unique_ptr<World> create_world_cpu(const SceneConfig& scene);
std::unique_ptr<World> create_world_cuda(const SceneConfig& scene);

// Host-side initial conditions shared by both backends.
struct InitialState {
  std::vector<float> pos, vel;   // 3N
  float mass_low = 0, h_low = 0; // level 0 particle mass (kg) and support (m)
  std::vector<float> bpos[2];    // 3M boundary positions, per level
  std::vector<int> bobject[2];   // M, per level
  std::vector<std::string> object_names;
};
InitialState build_initial_state(const SceneConfig& scene);
// Mass that gives rest density rho0 to an interior particle of a cubic lattice of
// spacing dx with support h and the density kernel: m = rho0 / sum_j W(x_i - x_j, h).
double lattice_mass(double rho0, double dx, double h, int density_kernel);
// Boundary volume psi calibrated on a fluid lattice of spacing dx (support h) lying
// dx/2 from a planar wall sampled with spacing db, so that its density is rho0.
double wall_volume(double dx, double h, double db, int density_kernel);

}  // namespace sph
