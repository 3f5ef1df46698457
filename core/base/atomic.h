// Integer atomics callable from kernel bodies on both backends (GCC builtins on the CPU,
// CUDA intrinsics on the GPU). Only integer atomics are used: their results do not
// depend on the order of the threads.
#pragma once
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

}  // namespace sph
