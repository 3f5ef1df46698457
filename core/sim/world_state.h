// Host copies of a world's complete state (checkpoints, issue 9) and the result of a
// guard pass. Plain data, no backend types: world.h declares the World methods that
// fill and consume them, core/sim/checkpoint.cpp writes and reads them as HDF5.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sph {

// One array of the state: a registered particle field (first `rows` particles) or an
// internal array (counters, next id, grid cell ranges, the gradient normalisation).
struct StateArray {
  std::string name;
  int type = 0;             // FieldType of a particle field; -1 for raw internal arrays
  int elem_bytes = 1;       // bytes per element
  std::vector<uint8_t> bytes;
  size_t count() const { return elem_bytes ? bytes.size() / size_t(elem_bytes) : 0; }
};

// Everything that step() reads: restoring it and stepping gives bit-identical results
// on the CPU backend. Fields hold particles [0, total) in their current (cell) order.
struct WorldState {
  int64_t steps = 0;
  double time = 0.0;
  int64_t capacity = 0;
  int64_t total = 0;                 // particles in the buffers (live + appended)
  std::vector<StateArray> fields;    // every registered field, by registration order
  std::vector<StateArray> internal;  // counters, next_id, gnorm, cell_start, cell_end
};

// The first offending particle of a guard pass (lowest array index among offenders).
struct GuardTrip {
  int64_t offenders = 0;  // 0: nothing tripped
  int reasons = 0;        // GuardReason bits of the offender
  int reasons_any = 0;    // GuardReason bits seen over all offenders
  int64_t index = -1;
  int64_t id = -1;
  int level = 0;
  int state = 0;
  float pos[3] = {0, 0, 0}, vel[3] = {0, 0, 0};
  float density = 0, pressure = 0, mass = 0, h = 0, blend = 0;
  int64_t step = -1;  // the step whose state tripped (World::steps() at the check)
};

}  // namespace sph
