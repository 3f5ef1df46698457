// Small float vector type used in kernel bodies on both backends (SI units).
#pragma once
#include <cmath>
#include "core/base/macros.h"

namespace sph {

struct Vec3 {
  float x = 0.f, y = 0.f, z = 0.f;
  SPH_HD constexpr Vec3() = default;
  SPH_HD constexpr Vec3(float a, float b, float c) : x(a), y(b), z(c) {}
  SPH_HD SPH_INLINE float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  SPH_HD SPH_INLINE float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

SPH_HD SPH_INLINE Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
SPH_HD SPH_INLINE Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
SPH_HD SPH_INLINE Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
SPH_HD SPH_INLINE Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
SPH_HD SPH_INLINE Vec3 operator*(float s, Vec3 a) { return {a.x * s, a.y * s, a.z * s}; }
SPH_HD SPH_INLINE Vec3 operator/(Vec3 a, float s) { return {a.x / s, a.y / s, a.z / s}; }
SPH_HD SPH_INLINE Vec3& operator+=(Vec3& a, Vec3 b) { a.x += b.x; a.y += b.y; a.z += b.z; return a; }
SPH_HD SPH_INLINE Vec3& operator-=(Vec3& a, Vec3 b) { a.x -= b.x; a.y -= b.y; a.z -= b.z; return a; }
SPH_HD SPH_INLINE Vec3& operator*=(Vec3& a, float s) { a.x *= s; a.y *= s; a.z *= s; return a; }
SPH_HD SPH_INLINE float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
SPH_HD SPH_INLINE float length2(Vec3 a) { return dot(a, a); }
SPH_HD SPH_INLINE float length(Vec3 a) { return sqrtf(dot(a, a)); }
SPH_HD SPH_INLINE Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
SPH_HD SPH_INLINE Vec3 vmin(Vec3 a, Vec3 b) { return {fminf(a.x, b.x), fminf(a.y, b.y), fminf(a.z, b.z)}; }
SPH_HD SPH_INLINE Vec3 vmax(Vec3 a, Vec3 b) { return {fmaxf(a.x, b.x), fmaxf(a.y, b.y), fmaxf(a.z, b.z)}; }

struct Int3 {
  int x = 0, y = 0, z = 0;
};

// Four packed floats, 16-byte aligned, so that a neighbour's data arrives in one
// 128-bit load (the packed neighbour arrays of DensityPass and ForcesPass).
struct alignas(16) Vec4 {
  float x = 0.f, y = 0.f, z = 0.f, w = 0.f;
};
SPH_HD SPH_INLINE Vec3 xyz(const Vec4& v) { return {v.x, v.y, v.z}; }
// Read-only loads of packed neighbour data: one LDG.128 through the read-only path on
// the GPU, a plain load on the CPU.
SPH_HD SPH_INLINE Vec4 load4(const Vec4* p, unsigned i) {
#ifdef __CUDA_ARCH__
  const float4 v = __ldg(reinterpret_cast<const float4*>(p) + i);
  return Vec4{v.x, v.y, v.z, v.w};
#else
  return p[i];
#endif
}
SPH_HD SPH_INLINE float load_w(const Vec4* p, unsigned i) {
#ifdef __CUDA_ARCH__
  return __ldg(&p[i].w);
#else
  return p[i].w;
#endif
}

}  // namespace sph
