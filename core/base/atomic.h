// Integer atomics callable from kernel bodies on both backends (GCC builtins on the CPU,
// CUDA intrinsics on the GPU). Only integer atomics are used: their results do not
// depend on the order of the threads.
#pragma once
#include <cstdint>

#include "core/base/macros.h"

namespace sph {

SPH_HD SPH_INLINE int atomic_add_i(int* p, int v) {
#if defined(__CUDA_ARCH__)
  return atomicAdd(p, v);
#else
  return __atomic_fetch_add(p, v, __ATOMIC_RELAXED);
#endif
}
SPH_HD SPH_INLINE int atomic_or_i(int* p, int v) {
#if defined(__CUDA_ARCH__)
  return atomicOr(p, v);
#else
  return __atomic_fetch_or(p, v, __ATOMIC_RELAXED);
#endif
}
SPH_HD SPH_INLINE int atomic_min_i(int* p, int v) {
#if defined(__CUDA_ARCH__)
  return atomicMin(p, v);
#else
  int cur = __atomic_load_n(p, __ATOMIC_RELAXED);
  while (v < cur && !__atomic_compare_exchange_n(p, &cur, v, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
  return cur;
#endif
}

SPH_HD SPH_INLINE void atomic_add_u64(unsigned long long* p, unsigned long long v) {
#if defined(__CUDA_ARCH__)
  atomicAdd(p, v);
#else
  __atomic_fetch_add(p, v, __ATOMIC_RELAXED);
#endif
}
SPH_HD SPH_INLINE void atomic_max_u64(unsigned long long* p, unsigned long long v) {
#if defined(__CUDA_ARCH__)
  atomicMax(p, v);
#else
  unsigned long long cur = __atomic_load_n(p, __ATOMIC_RELAXED);
  while (v > cur && !__atomic_compare_exchange_n(p, &cur, v, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
#endif
}

// The bits of a value as another type of the same size (both backends), and the bits of a
// float and back: non-negative floats order as their bits do, so an integer atomic max of
// the bits is a max of the floats (SkinPackPass, the statistics, the guards' record).
template <class To, class From>
SPH_HD SPH_INLINE To bits_as(From v) {
  static_assert(sizeof(To) == sizeof(From), "bits_as: the types differ in size");
  union {
    From f;
    To t;
  } c{v};
  return c.t;
}
SPH_HD SPH_INLINE uint32_t bits_of_float(float f) { return bits_as<uint32_t>(f); }
SPH_HD SPH_INLINE float float_of_bits32(uint32_t u) { return bits_as<float>(u); }
// *p = max(*p, v). On CUDA the active threads of the warp reduce their values first and
// one of them makes the atomic (sm_80 and later), so that many threads raising one maximum
// do not queue at one address.
SPH_HD SPH_INLINE void atomic_max_u32(uint32_t* p, uint32_t v) {
#if defined(__CUDA_ARCH__)
#if __CUDA_ARCH__ >= 800
  const unsigned mask = __activemask();
  const unsigned m = __reduce_max_sync(mask, v);
  unsigned lane;
  asm("mov.u32 %0, %%laneid;" : "=r"(lane));
  if (lane == unsigned(__ffs(int(mask)) - 1) && m != 0u) atomicMax(p, m);
#else
  if (v != 0u) atomicMax(p, v);
#endif
#else
  uint32_t cur = __atomic_load_n(p, __ATOMIC_RELAXED);
  while (v > cur && !__atomic_compare_exchange_n(p, &cur, v, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
#endif
}

}  // namespace sph
