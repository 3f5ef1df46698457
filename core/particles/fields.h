// Per-particle fields are declared, not hand-sorted: every field registered with the
// store is permuted by the sort, copied to split children and combined on merges by
// its policy. Core fields have fixed ids; strategies register more by name.
#pragma once
#include <cstdint>
#include <string>

#include "core/base/macros.h"

namespace sph {

enum class FieldType : uint8_t { F32, Vec3, I8, I32, I64 };

inline size_t field_type_bytes(FieldType t) {
  switch (t) {
    case FieldType::F32: return 4;
    case FieldType::Vec3: return 12;
    case FieldType::I8: return 1;
    case FieldType::I32: return 4;
    case FieldType::I64: return 8;
  }
  return 0;
}

// What a split child receives, and what a merged particle receives from its eight.
enum class SplitPolicy : uint8_t { Copy, Zero, Core };     // Core: set by the split driver
enum class MergePolicy : uint8_t { Average, Zero, Core };  // Average: mean of the eight

struct FieldDesc {
  std::string name;
  FieldType type = FieldType::F32;
  SplitPolicy split = SplitPolicy::Copy;
  MergePolicy merge = MergePolicy::Average;
  // Rewritten for every live particle each step before anything reads it (density,
  // pressure, neighbour count): the reorder at the start of a step skips it. Its values
  // between steps are in the order of the last reorder, like every other field's.
  bool transient = false;
};

// Fixed ids of the core fields (registered first, in this order).
enum CoreField : int {
  F_POS = 0,    // Vec3 position (m)
  F_VEL,        // Vec3 velocity (m/s)
  F_MASS,       // F32 mass (kg)
  F_H,          // F32 support radius (m)
  F_DENSITY,    // F32 (kg/m^3)
  F_PRESSURE,   // F32 (Pa)
  F_LEVEL,      // I8: 0 low resolution (base), 1 high resolution
  F_STATE,      // I8: ParticleState
  F_BLEND,      // F32 blending coefficient Lambda (Eq. 7)
  F_ID,         // I64 stable id
  F_BORN,       // I32 step at which the particle was created (hysteresis)
  F_SURFACE,    // I8 surface flag written by the SurfaceDetector
  F_ENERGY,     // F32 turbulence energy / split score written by the SplitCriterion
  F_NBRS,       // I32 number of neighbours found in the last density pass
  F_DECISION,   // I8 split/merge decision written by the SplitCriterion
  kNumCoreFields
};

// Values of the decision field written by a SplitCriterion.
enum : int8_t { kDecideNone = 0, kDecideSplit = 1, kDecideMerge = 2 };

enum ParticleState : int8_t { kStateDefault = 0, kStateInsert = 1, kStateDelete = 2 };

// A particle in delete state whose Lambda reached 0 is gone: the next sort drops it.
SPH_HD inline bool is_removed(int8_t state, float blend) { return state == kStateDelete && blend <= 0.f; }

}  // namespace sph
