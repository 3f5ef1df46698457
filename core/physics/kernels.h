// Smoothing kernels of Mueller, Charypar and Gross 2003 ("Particle-based fluid simulation
// for interactive applications"), with h the support radius: poly6 for density, the
// spiky gradient for pressure, the viscosity Laplacian for viscosity; the cohesion
// kernel of Akinci, Akinci and Teschner 2013 ("Versatile surface tension and adhesion
// for SPH fluids", Eq. 2); and the cubic B-spline as an optional density kernel.
// Mixed-scale pairs use the average of both supports (Eq. 6), or optionally the larger
// support for density and pressure (kMixedLargerSupport).
#pragma once
#include "core/base/vec.h"

namespace sph {

constexpr float kPi = 3.14159265358979323846f;

// poly6: W(r,h) = 315 / (64 pi h^9) (h^2 - r^2)^3 for r <= h.
SPH_HD SPH_INLINE float w_poly6(float r2, float h) {
  float h2 = h * h;
  if (r2 >= h2) return 0.f;
  float d = h2 - r2;
  float h3 = h2 * h;
  return 315.f / (64.f * kPi * h3 * h3 * h3) * d * d * d;
}

// Spiky kernel itself: W(r,h) = 15 / (pi h^6) (h - r)^3 for r <= h. Used as the default
// density kernel so that density and pressure gradient come from one kernel: with
// poly6 density and the spiky gradient, the pressure force is not the gradient of the
// internal energy and a stiff Tait fluid gains energy at every compression (see
// docs/physics.md for the measurement).
SPH_HD SPH_INLINE float w_spiky(float r2, float h) {
  if (r2 >= h * h) return 0.f;
  float d = h - sqrtf(r2);
  float h3 = h * h * h;
  return 15.f / (kPi * h3 * h3) * d * d * d;
}

// Cubic B-spline (M4) of Monaghan and Lattanzio 1985 ("A refined particle method for
// astrophysical problems", A&A 149), written with the support radius h (smoothing length
// h/2): W = 8/(pi h^3) (1 - 6q^2 + 6q^3) for q = r/h < 1/2, 16/(pi h^3) (1 - q)^3 for
// 1/2 <= q < 1. Its lattice sum at h = 2 dx is within 0.2% of 1 wherever the lattice is
// sampled (spiky: 0.94 to 1.24), so a particle that sees a lattice of the other scale,
// or a child that sees its parents, gets rest density (docs/physics.md, "Kernels").
SPH_HD SPH_INLINE float w_cubic(float r2, float h) {
  if (r2 >= h * h) return 0.f;
  const float q = sqrtf(r2) / h;
  const float s = 8.f / (kPi * h * h * h);
  if (q < 0.5f) return s * (1.f + 6.f * q * q * (q - 1.f));
  const float d = 1.f - q;
  return s * 2.f * d * d * d;
}
// Its gradient: dW/dr = 8/(pi h^4) (18q^2 - 12q) for q < 1/2, -48/(pi h^4) (1 - q)^2 after.
SPH_HD SPH_INLINE Vec3 grad_cubic(Vec3 r, float rlen, float h) {
  if (rlen >= h || rlen <= 1e-12f) return Vec3{};
  const float q = rlen / h;
  const float s = 8.f / (kPi * h * h * h * h);
  float dw;
  if (q < 0.5f) {
    dw = s * q * (18.f * q - 12.f);
  } else {
    const float d = 1.f - q;
    dw = -6.f * s * d * d;
  }
  return r * (dw / rlen);
}

enum DensityKernel : int { kDensitySpiky = 0, kDensityPoly6 = 1, kDensityCubic = 2 };
// The kernel choice (SphConsts::density_kernel) is a DensityKernel, or-ed with this flag
// when mixed-scale pairs use the kernel of the larger support (physics.mixed_kernel =
// "larger_support") for density and pressure instead of Eq. 6's average of both. Both are
// symmetric in i and j. With Eq. 6, a high-resolution particle samples the coarse
// particles with its own support h_H = dx_L, one coarse spacing, which no kernel resolves:
// a split child's first density is 0.66 to 1.09 rho0 (spiky) and the column rings;
// docs/physics.md gives the measurements of both modes.
// A third mode, kMixedGather (physics.mixed_kernel = "gather"), is not a pair kernel: each
// particle sums its density with its own support (gather), and a high-resolution particle
// near low-resolution ones takes a support up to h_L (GatherSupportPass), so that no
// particle mixes two kernel widths in its own density; pressure gradients stay
// the Eq. 6 average of both particles' supports (antisymmetric). docs/physics.md,
// "Kernels for two scales", says why: with a pair kernel, a fine particle next to coarse
// ones counts the coarse side with one width and its own side with another.
constexpr int kKernelMask = 15;
constexpr int kMixedLargerSupport = 16;
constexpr int kMixedGather = 32;

// Gradient of poly6: -6 * 315 / (64 pi h^9) (h^2 - r^2)^2 r.
SPH_HD SPH_INLINE Vec3 grad_poly6(Vec3 r, float rlen, float h) {
  if (rlen >= h) return Vec3{};
  float h2 = h * h, d = h2 - rlen * rlen, h3 = h2 * h;
  return r * (-6.f * 315.f / (64.f * kPi * h3 * h3 * h3) * d * d);
}
SPH_HD SPH_INLINE float w_density(float r2, float h, int kind) {
  kind &= kKernelMask;
  return kind == kDensityPoly6 ? w_poly6(r2, h) : kind == kDensityCubic ? w_cubic(r2, h) : w_spiky(r2, h);
}
SPH_HD SPH_INLINE float w_density_avg(float r2, float hi, float hj, int kind) {
  if (hi == hj) return w_density(r2, hi, kind);
  if (kind & kMixedLargerSupport) return w_density(r2, hi > hj ? hi : hj, kind);
  return 0.5f * (w_density(r2, hi, kind) + w_density(r2, hj, kind));
}
// The weight of neighbour j in particle i's density sum: the pair kernel above, or with
// kMixedGather i's own support only (every density sum of the engine goes through here).
SPH_HD SPH_INLINE float w_density_sum(float r2, float hi, float hj, int kind) {
  return (kind & kMixedGather) ? w_density(r2, hi, kind) : w_density_avg(r2, hi, hj, kind);
}

// Spiky gradient: grad W(r,h) = -45 / (pi h^6) (h - r)^2 r/|r| for 0 < r <= h.
SPH_HD SPH_INLINE Vec3 grad_spiky(Vec3 r, float rlen, float h) {
  if (rlen >= h || rlen <= 1e-12f) return Vec3{};
  float d = h - rlen;
  float h3 = h * h * h;
  float c = -45.f / (kPi * h3 * h3) * d * d / rlen;
  return r * c;
}

// Viscosity Laplacian: lap W(r,h) = 45 / (pi h^6) (h - r) for r <= h.
SPH_HD SPH_INLINE float lap_visc(float rlen, float h) {
  if (rlen >= h) return 0.f;
  float h3 = h * h * h;
  return 45.f / (kPi * h3 * h3) * (h - rlen);
}

// Akinci 2013 cohesion spline C(r,h) (Eq. 2 there), support h.
SPH_HD SPH_INLINE float c_cohesion(float r, float h) {
  if (r >= h || r <= 0.f) return 0.f;
  float h3 = h * h * h;
  float k = 32.f / (kPi * h3 * h3 * h3);
  float a = (h - r) * (h - r) * (h - r) * r * r * r;
  if (2.f * r > h) return k * a;
  return k * (2.f * a - h3 * h3 / 64.f);
}

// Eq. 6: averaged kernels of the two supports, so that i->j and j->i are symmetric.
SPH_HD SPH_INLINE float w_poly6_avg(float r2, float hi, float hj) {
  return hi == hj ? w_poly6(r2, hi) : 0.5f * (w_poly6(r2, hi) + w_poly6(r2, hj));
}
SPH_HD SPH_INLINE Vec3 grad_spiky_avg(Vec3 r, float rlen, float hi, float hj) {
  return hi == hj ? grad_spiky(r, rlen, hi) : (grad_spiky(r, rlen, hi) + grad_spiky(r, rlen, hj)) * 0.5f;
}
// Pressure-gradient kernel: always the gradient of the density kernel, so that the
// pressure force is the exact derivative of the internal energy (no energy pumping).
SPH_HD SPH_INLINE Vec3 grad_pressure(Vec3 r, float rlen, float h, int kind) {
  kind &= kKernelMask;
  return kind == kDensityPoly6   ? grad_poly6(r, rlen, h)
         : kind == kDensityCubic ? grad_cubic(r, rlen, h)
                                 : grad_spiky(r, rlen, h);
}
SPH_HD SPH_INLINE Vec3 grad_pressure_avg(Vec3 r, float rlen, float hi, float hj, int kind) {
  if (hi == hj) return grad_pressure(r, rlen, hi, kind);
  if (kind & kMixedLargerSupport) return grad_pressure(r, rlen, hi > hj ? hi : hj, kind);
  return (grad_pressure(r, rlen, hi, kind) + grad_pressure(r, rlen, hj, kind)) * 0.5f;
}
SPH_HD SPH_INLINE float lap_visc_avg(float rlen, float hi, float hj) {
  return hi == hj ? lap_visc(rlen, hi) : 0.5f * (lap_visc(rlen, hi) + lap_visc(rlen, hj));
}
SPH_HD SPH_INLINE float c_cohesion_avg(float r, float hi, float hj) {
  return hi == hj ? c_cohesion(r, hi) : 0.5f * (c_cohesion(r, hi) + c_cohesion(r, hj));
}

// Tait equation (Eq. 5), negative pressures clamped to zero (free-surface WCSPH, Becker
// and Teschner 2007): attraction at the surface is modelled by the cohesion term instead.
SPH_HD SPH_INLINE float tait_pressure(float rho, float rho0, float B, float gamma) {
  float ratio = rho / rho0;
  float p = (gamma == 7.f) ? B * ((ratio * ratio * ratio) * (ratio * ratio * ratio) * ratio - 1.f)
                           : B * (powf(ratio, gamma) - 1.f);
  return p > 0.f ? p : 0.f;
}

}  // namespace sph
