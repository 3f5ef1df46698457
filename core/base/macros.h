// Spindrift: one source for CPU and GPU (pbrt-v4 style). Functions callable from
// kernels carry SPH_HD; under nvcc they become __host__ __device__.
#pragma once
#if defined(__CUDACC__)
#define SPH_HD __host__ __device__
#define SPH_INLINE __forceinline__
#else
#define SPH_HD
#define SPH_INLINE inline
#endif
