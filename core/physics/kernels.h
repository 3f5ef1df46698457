// Smoothing kernels of Mueller, Charypar and Gross 2003 ("Particle-based fluid simulation
// for interactive applications"), with h the support radius: poly6 for density, the
// spiky gradient for pressure, the viscosity Laplacian for viscosity; and the cohesion
// kernel of Akinci, Akinci and Teschner 2013 ("Versatile surface tension and adhesion
// for SPH fluids", Eq. 2). Mixed-scale pairs use the average of both supports (Eq. 6).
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

enum DensityKernel : int { kDensitySpiky = 0, kDensityPoly6 = 1 };

// Gradient of poly6: -6 * 315 / (64 pi h^9) (h^2 - r^2)^2 r.
SPH_HD SPH_INLINE Vec3 grad_poly6(Vec3 r, float rlen, float h) {
  if (rlen >= h) return Vec3{};
  float h2 = h * h, d = h2 - rlen * rlen, h3 = h2 * h;
  return r * (-6.f * 315.f / (64.f * kPi * h3 * h3 * h3) * d * d);
}
SPH_HD SPH_INLINE float w_density(float r2, float h, int kind) {
  return kind == kDensityPoly6 ? w_poly6(r2, h) : w_spiky(r2, h);
}
SPH_HD SPH_INLINE float w_density_avg(float r2, float hi, float hj, int kind) {
  return hi == hj ? w_density(r2, hi, kind) : 0.5f * (w_density(r2, hi, kind) + w_density(r2, hj, kind));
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
  return kind == kDensityPoly6 ? grad_poly6(r, rlen, h) : grad_spiky(r, rlen, h);
}
SPH_HD SPH_INLINE Vec3 grad_pressure_avg(Vec3 r, float rlen, float hi, float hj, int kind) {
  return hi == hj ? grad_pressure(r, rlen, hi, kind)
                  : (grad_pressure(r, rlen, hi, kind) + grad_pressure(r, rlen, hj, kind)) * 0.5f;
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
