// The three strategy interfaces of the design card. Strategies are host objects called
// about once per step; they read particle views and write into arrays the core owns
// (the surface flag, the split score and the split/merge decision fields). Inside, work is
// launched as concrete functors on the strategy's backend (see strategies/). The core
// never calls a strategy per particle.
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include <stdexcept>

#include "core/config/params.h"
#include "core/particles/fields.h"
#include "core/config/scene.h"
#include "core/physics/sph_passes.h"
#include "core/sim/camera.h"

namespace sph {

// Lets a strategy declare per-particle fields before the store is allocated. The core
// permutes them with every sort and applies their split and merge policies.
class FieldRegistrar {
 public:
  virtual ~FieldRegistrar() = default;
  virtual int add(const FieldDesc& d) = 0;  // returns the field id; duplicate names fail
};

// Everything a strategy may read or write in one call. All pointers are in the memory
// space of the world's backend. Live particles are [0, *live) (device counter); launch
// with Exec::for_each_dev(name, live, capacity, functor).
struct StrategyContext {
  ParticleView P;           // core fields; P.surface, P.energy and decision are outputs
  int8_t* decision;         // per particle: kDecideSplit, kDecideMerge or kDecideNone
  GridView grids[2];        // level 0 (cells h_L) and level 1 (cells h_H)
  BoundaryView bnd;
  SphConsts C;
  const int* live;          // device counter of live particles
  int64_t capacity;
  int64_t step;
  double time;
  const SceneConfig* scene;
  CameraState camera;       // the world's camera at this step (World::camera())
  void* const* fields = nullptr;  // every field's array by id (valid for this call only)
  size_t num_fields = 0;
  // Threads per particle for neighbour passes run with Exec::for_each_team_dev (the
  // world's lanes_per_particle, "auto" resolved): more than 1 while the particles alone
  // do not fill the GPU.
  int lanes = 1;
  // Per particle (x, h) as the density pass used them (NeighborPack::posh): h is P.h, or
  // with physics.mixed_kernel = "gather" the support a fine particle takes next to coarse
  // ones (GatherSupportPass). Valid after the density pass (BlendingScheme hooks).
  const Vec4* support = nullptr;
  template <class T>
  T* field(int id) const {
    if (id < 0 || size_t(id) >= num_fields) throw std::out_of_range("StrategyContext::field: no field " + std::to_string(id));
    return static_cast<T*>(fields[id]);
  }
};

// Marks surface particles: writes P.surface[i] = 1 (surface) or 0.
class SurfaceDetector {
 public:
  virtual ~SurfaceDetector() = default;
  virtual const char* id() const = 0;
  virtual void register_fields(FieldRegistrar& /*r*/) {}
  virtual void detect(const StrategyContext& ctx) = 0;
};

// Decides which low-resolution particles split and which high-resolution particles may
// merge: writes decision[i] (and a score into P.energy[i]). Runs after the detector.
class SplitCriterion {
 public:
  virtual ~SplitCriterion() = default;
  virtual const char* id() const = 0;
  virtual void register_fields(FieldRegistrar& /*r*/) {}
  virtual bool needs_surface() const = 0;  // false: the detector is not run
  virtual void decide(const StrategyContext& ctx) = 0;
};

// How particles fade in and out (Section 4.2.1). configure() sets the blend increment and
// the velocity limit used by the core passes; on_step() may do extra per-step work.
class BlendingScheme {
 public:
  virtual ~BlendingScheme() = default;
  virtual const char* id() const = 0;
  virtual void register_fields(FieldRegistrar& /*r*/) {}
  virtual void configure(SphConsts& C, float& delta_lambda) = 0;
  virtual void on_step(const StrategyContext& /*ctx*/) {}
  // Right after the density pass, before the forces (adaptive worlds only): may correct
  // the density and pressure (and velocity) of particles in transition. Default: nothing.
  virtual void after_density(const StrategyContext& /*ctx*/) {}
  // Whether after_density() may change density or pressure. The density pass writes the
  // packed (rho, p / rho^2, 1 / F, p) that the forces read; when this is true (the safe
  // default) the core packs them again after the hook. A scheme whose hook does nothing
  // returns false and saves that pass.
  virtual bool changes_density() const { return true; }
  // Whether on_step() and after_density() launch the same work on every step that makes
  // no split/merge decision: only Exec launches, copies and fills, with arguments that do
  // not change from step to step (no host reads, no step or time in a kernel argument).
  // Then the CUDA backend may record a step once as a CUDA graph and replay it
  // (performance.cuda_graphs). The safe default is false: graphs stay off for the scheme.
  virtual bool graph_safe() const { return false; }
  // Whether on_step() does anything. It runs between the forces and the integration; a
  // scheme without it returns false, and on steps that make no split/merge decision the
  // core then integrates each particle at the end of its forces pass (one pass fewer,
  // the same arithmetic; performance.fuse_integrate). The safe default is true.
  virtual bool has_step_hook() const { return true; }
};

}  // namespace sph
