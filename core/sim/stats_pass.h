// WorldStats reduced on the device (issue 8: no per-frame download of whole particle
// arrays just to learn a dozen numbers). Integer atomics only, so the result does not
// depend on thread order: sums are exact integers or fixed point (2^-32), maxima are
// taken over the bit patterns of non-negative floats (NaN and infinity compare largest,
// so a blow-up still shows as a non-finite max_speed).
#pragma once
#include <cstdint>

#include "core/base/atomic.h"
#include "core/base/vec.h"
#include "core/particles/fields.h"

namespace sph {

enum StatsSlot : int {
  S_APPENDED = 0,  // particles appended this step (no density yet): counted, no density stats
  S_KEPT,          // live particles with a density
  S_LEVEL0,
  S_LEVEL1,
  S_STATE0,
  S_STATE1,
  S_STATE2,
  S_NB_SUM,
  S_MAX_ERR,    // float bits of max(0, (rho - rho0) / rho0)
  S_MAX_SPEED,  // float bits of max |v|
  S_ERR_SUM,    // sum of |rho - rho0| / rho0 over interior particles, fixed point 2^-32
  S_NIN,        // interior particles (>= 75% of the mean neighbour count)
  kNumStatsSlots
};
constexpr int kStatsThreads = 4096;  // each thread reduces a strided share, then one atomic per slot

SPH_HD SPH_INLINE unsigned long long float_bits(float f) { return bits_of_float(f); }

// The inverse of float_bits, for the host side of World::stats().
inline float float_of_bits(unsigned long long bits) { return float_of_bits32(uint32_t(bits)); }

struct StatsView {
  const float* rho;
  const int8_t* level;
  const int8_t* state;
  const float* blend;
  const int* nbrs;
  const Vec3* vel;
  const int* total;  // particles in the buffer
  const int* live;   // [0, live) have a density
  float rho0;
  unsigned long long* acc;  // kNumStatsSlots, zeroed before the first pass
};

// Pass 1: counts, neighbour sum, maxima.
struct StatsCountPass {
  StatsView V;
  SPH_HD void operator()(int t) const {
    const int n = *V.total, live = *V.live;
    unsigned long long c[kNumStatsSlots] = {};
    float max_err = 0.f, max_speed = 0.f;
    bool nonfinite = false;
    for (int i = t; i < n; i += kStatsThreads) {
      if (is_removed(V.state[i], V.blend[i])) continue;
      c[S_LEVEL0 + (V.level[i] & 1)]++;
      if (V.state[i] >= 0 && V.state[i] < 3) c[S_STATE0 + V.state[i]]++;
      if (i >= live) {
        c[S_APPENDED]++;
        continue;
      }
      c[S_KEPT]++;
      c[S_NB_SUM] += unsigned(V.nbrs[i] > 0 ? V.nbrs[i] : 0);
      const float e = (V.rho[i] - V.rho0) / V.rho0;
      if (e > max_err) max_err = e;
      const float s = length(V.vel[i]);
      if (!(s <= max_speed)) {  // also takes NaN, which then stays
        if (s != s) nonfinite = true;
        max_speed = s;
      }
    }
    for (int k = 0; k < kNumStatsSlots; ++k)
      if (c[k]) atomic_add_u64(&V.acc[k], c[k]);
    atomic_max_u64(&V.acc[S_MAX_ERR], float_bits(max_err));
    atomic_max_u64(&V.acc[S_MAX_SPEED], nonfinite ? 0x7fc00000ull : float_bits(max_speed));
  }
};

// Pass 2: mean density error over interior particles (needs pass 1's mean neighbour count).
struct StatsErrorPass {
  StatsView V;
  SPH_HD void operator()(int t) const {
    const int n = *V.total, live = *V.live;
    const double kept = double(V.acc[S_KEPT]);
    const double thr = kept > 0 ? 0.75 * double(V.acc[S_NB_SUM]) / kept : 0.0;
    unsigned long long sum = 0, nin = 0;
    const int end = n < live ? n : live;
    for (int i = t; i < end; i += kStatsThreads) {
      if (is_removed(V.state[i], V.blend[i]) || double(V.nbrs[i]) < thr) continue;
      float e = fabsf((V.rho[i] - V.rho0) / V.rho0);
      if (!(e <= 100.f)) e = 100.f;  // clamp (and NaN) so that the fixed-point sum cannot overflow
      sum += (unsigned long long)(double(e) * 4294967296.0);
      ++nin;
    }
    if (nin) {
      atomic_add_u64(&V.acc[S_ERR_SUM], sum);
      atomic_add_u64(&V.acc[S_NIN], nin);
    }
  }
};

}  // namespace sph
