// Guards (issue 9): one pass over the particles on the device that finds particles in
// an impossible state (not finite, density ratio out of bounds, too fast, outside the
// domain). It writes only a tiny record: the number of offenders and the lowest array
// index among them (integer atomics: the result does not depend on thread order). The
// host reads the record (8 bytes) every guards.check_every steps and, on a trip,
// downloads that one particle to name it. No per-particle host work, no allocation.
#pragma once
#include <cstdint>

#include "core/base/atomic.h"
#include "core/base/vec.h"
#include "core/particles/fields.h"
#include "core/physics/sph_passes.h"

namespace sph {

// What a guard looks at; the bits of GuardRecord::reasons.
enum GuardReason : int {
  kGuardFinite = 1,   // NaN or infinite position, velocity or density
  kGuardDensity = 2,  // rho/rho0 outside [density_min, density_max]
  kGuardSpeed = 4,    // |v| above speed_limit
  kGuardDomain = 8,   // position outside the domain grown by domain_margin
};

// Device-side limits (absolute values, resolved from the scene by the host).
struct GuardLimits {
  int enabled_mask = 0;  // GuardReason bits that are checked
  float rho_lo = 0.f, rho_hi = 0.f;  // kg/m^3 (rho_hi <= 0: no upper bound)
  float speed2 = 0.f;                // squared speed limit (m^2/s^2)
  Vec3 lo, hi;                       // guard box (m)
};

// record[0]: offender count, record[1]: lowest offending index (INT_MAX: none),
// record[2]: OR of the reasons seen (any offender), record[3..]: the offender as
// GuardCapturePass copies it (so that a lagged read still names the particle as it was).
constexpr int kGuardRecordInts = 20;
enum GuardSlot : int {
  kGsReasons = 3, kGsIdLo = 4, kGsIdHi = 5, kGsLevel = 6, kGsState = 7, kGsPos = 8, kGsVel = 11,
  kGsDensity = 14, kGsPressure = 15, kGsMass = 16, kGsH = 17, kGsBlend = 18,
};
SPH_HD SPH_INLINE int guard_bits(float v) { return bits_as<int>(v); }
SPH_HD SPH_INLINE float guard_float(int v) { return bits_as<float>(v); }
constexpr int kGuardNone = 0x7fffffff;

SPH_HD SPH_INLINE bool guard_finite(float v) { return v == v && v - v == 0.f; }  // NaN and inf fail

// Reasons particle i trips (0: none). Host and device use the same function.
SPH_HD SPH_INLINE int guard_reasons(const GuardLimits& g, Vec3 x, Vec3 v, float rho) {
  int r = 0;
  const bool fin = guard_finite(x.x) && guard_finite(x.y) && guard_finite(x.z) && guard_finite(v.x) &&
                   guard_finite(v.y) && guard_finite(v.z) && guard_finite(rho);
  if (!fin) return (g.enabled_mask & kGuardFinite) ? kGuardFinite : 0;
  if ((g.enabled_mask & kGuardDensity) && (rho < g.rho_lo || (g.rho_hi > 0.f && rho > g.rho_hi))) r |= kGuardDensity;
  if ((g.enabled_mask & kGuardSpeed) && length2(v) > g.speed2) r |= kGuardSpeed;
  if (g.enabled_mask & kGuardDomain)
    for (int a = 0; a < 3; ++a)
      if (x[a] < g.lo[a] || x[a] > g.hi[a]) r |= kGuardDomain;
  return r;
}

// Over [0, total): particles appended this step (split children, merged particles)
// carry their parents' state and are checked too; removed particles are skipped.
struct GuardPass {
  const Vec3* pos;
  const Vec3* vel;
  const float* rho;
  const int8_t* state;
  const float* blend;
  GuardLimits g;
  int* record;
  SPH_HD void operator()(int i) const {
    if (is_removed(state[i], blend[i])) return;
    int r = guard_reasons(g, pos[i], vel[i], rho[i]);
    if (!r) return;
    atomic_add_i(record + 0, 1);
    atomic_min_i(record + 1, i);
    atomic_or_i(record + 2, r);
  }
};

// Resets the record on the device (no host round trip).
struct GuardResetPass {
  int* record;
  SPH_HD void operator()(int) const {
    record[0] = 0;
    record[1] = kGuardNone;
    record[2] = 0;
    record[3] = 0;
  }
};

// One thread, after GuardPass: copies the lowest-index offender into the record.
struct GuardCapturePass {
  ParticleView P;
  GuardLimits g;
  int* record;
  SPH_HD void operator()(int) const {
    if (record[0] == 0 || record[1] == kGuardNone) return;
    const int i = record[1];
    record[kGsReasons] = guard_reasons(g, P.pos[i], P.vel[i], P.rho[i]);
    const int64_t id = P.id[i];
    record[kGsIdLo] = int(uint32_t(uint64_t(id) & 0xffffffffu));
    record[kGsIdHi] = int(uint32_t(uint64_t(id) >> 32));
    record[kGsLevel] = P.level[i];
    record[kGsState] = P.state[i];
    for (int a = 0; a < 3; ++a) {
      record[kGsPos + a] = guard_bits(P.pos[i][a]);
      record[kGsVel + a] = guard_bits(P.vel[i][a]);
    }
    record[kGsDensity] = guard_bits(P.rho[i]);
    record[kGsPressure] = guard_bits(P.p[i]);
    record[kGsMass] = guard_bits(P.mass[i]);
    record[kGsH] = guard_bits(P.h[i]);
    record[kGsBlend] = guard_bits(P.blend[i]);
  }
};

}  // namespace sph
