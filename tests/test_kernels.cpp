// Kernel properties (Mueller et al. 2003): normalisation, gradient antisymmetry and
// consistency with the derivative of the spiky kernel, zero outside the support.
#include <gtest/gtest.h>

#include <cmath>

#include "core/physics/kernels.h"

using namespace sph;

namespace {
// Integral of f(r) over the ball of radius h, by a fine radial midpoint rule.
template <class F>
double radial_integral(F f, double h, int n = 200000) {
  double s = 0, dr = h / n;
  for (int k = 0; k < n; ++k) {
    double r = (k + 0.5) * dr;
    s += 4.0 * M_PI * r * r * f(r) * dr;
  }
  return s;
}
float spiky(float r, float h) {  // the spiky kernel itself: 15/(pi h^6) (h-r)^3
  return r < h ? 15.f / (kPi * std::pow(h, 6.f)) * std::pow(h - r, 3.f) : 0.f;
}
}  // namespace

class KernelSupport : public ::testing::TestWithParam<float> {};

TEST_P(KernelSupport, Poly6IntegratesToOne) {
  float h = GetParam();
  double I = radial_integral([&](double r) { return double(w_poly6(float(r * r), h)); }, h);
  EXPECT_NEAR(I, 1.0, 1e-4);
}

TEST_P(KernelSupport, AveragedKernelIntegratesToOne) {
  float h = GetParam();
  double I = radial_integral([&](double r) { return double(w_poly6_avg(float(r * r), h, 0.5f * h)); }, h);
  EXPECT_NEAR(I, 1.0, 1e-4);
}

TEST_P(KernelSupport, SpikyGradientMatchesDerivativeAndIsAntisymmetric) {
  float h = GetParam();
  for (float t : {0.1f, 0.3f, 0.55f, 0.8f, 0.95f}) {
    float r = t * h;
    Vec3 d{r * 0.6f, r * 0.0f, r * 0.8f};
    Vec3 g = grad_spiky(d, r, h);
    Vec3 gm = grad_spiky(-d, r, h);
    EXPECT_FLOAT_EQ(g.x, -gm.x);
    EXPECT_FLOAT_EQ(g.z, -gm.z);
    float eps = 1e-4f * h;
    float dW = (spiky(r + eps, h) - spiky(r - eps, h)) / (2 * eps);
    EXPECT_NEAR(length(g), std::fabs(dW), 2e-3f * std::fabs(dW));
    EXPECT_LT(dot(g, d), 0.f);  // points towards the neighbour: repulsive pressure
  }
}

TEST_P(KernelSupport, ZeroOutsideSupport) {
  float h = GetParam();
  for (float t : {1.0f, 1.01f, 2.0f, 10.f}) {
    float r = t * h;
    EXPECT_EQ(w_poly6(r * r, h), 0.f);
    EXPECT_EQ(length(grad_spiky(Vec3{r, 0, 0}, r, h)), 0.f);
    EXPECT_EQ(lap_visc(r, h), 0.f);
    EXPECT_EQ(c_cohesion(r, h), 0.f);
  }
  EXPECT_GT(w_poly6(0.f, h), 0.f);
  EXPECT_GT(lap_visc(0.5f * h, h), 0.f);
}

TEST_P(KernelSupport, ViscosityLaplacianIsPositiveAndDecreasing) {
  float h = GetParam();
  float prev = lap_visc(0.f, h);
  for (int k = 1; k < 10; ++k) {
    float v = lap_visc(0.1f * k * h, h);
    EXPECT_GT(v, 0.f);
    EXPECT_LT(v, prev);
    prev = v;
  }
}

TEST_P(KernelSupport, CubicSplineIntegratesToOneAndItsGradientIsItsDerivative) {
  float h = GetParam();
  double I = radial_integral([&](double r) { return double(w_cubic(float(r * r), h)); }, h);
  EXPECT_NEAR(I, 1.0, 1e-4);
  EXPECT_EQ(w_cubic(h * h, h), 0.f);
  EXPECT_EQ(length(grad_cubic(Vec3{h, 0, 0}, h, h)), 0.f);
  EXPECT_EQ(length(grad_cubic(Vec3{}, 0.f, h)), 0.f);
  // Continuous at q = 1/2, where the two pieces meet.
  const float a = 0.4999f * h, b = 0.5001f * h;
  EXPECT_NEAR(w_cubic(a * a, h), w_cubic(b * b, h), 2e-3f * w_cubic(a * a, h));  // the slope over the gap is 0.12%
  for (float t : {0.1f, 0.3f, 0.45f, 0.55f, 0.8f, 0.95f}) {
    float r = t * h;
    Vec3 d{r * 0.6f, r * 0.0f, r * 0.8f};
    Vec3 g = grad_cubic(d, r, h);
    float eps = 1e-3f * h;
    float dW = (w_cubic((r + eps) * (r + eps), h) - w_cubic((r - eps) * (r - eps), h)) / (2 * eps);
    EXPECT_NEAR(length(g), std::fabs(dW), 3e-3f * std::fabs(dW)) << "q = " << t;
    EXPECT_LT(dot(g, d), 0.f);
    Vec3 gk = grad_pressure(d, r, h, kDensityCubic);
    EXPECT_EQ(gk.x, g.x);
    EXPECT_EQ(w_density(r * r, h, kDensityCubic | kMixedLargerSupport), w_cubic(r * r, h));
  }
}

INSTANTIATE_TEST_SUITE_P(Supports, KernelSupport, ::testing::Values(0.01f, 0.0486f, 0.5f, 2.0f));

TEST(Tait, PressureAtRestIsZeroAndGrowsWithCompression) {
  EXPECT_FLOAT_EQ(tait_pressure(1000.f, 1000.f, 1e5f, 7.f), 0.f);
  EXPECT_EQ(tait_pressure(990.f, 1000.f, 1e5f, 7.f), 0.f);  // clamped in expansion
  float p1 = tait_pressure(1010.f, 1000.f, 1e5f, 7.f);
  EXPECT_NEAR(p1, 1e5 * (std::pow(1.01, 7) - 1), 5.0);
  EXPECT_NEAR(tait_pressure(1010.f, 1000.f, 30.f, 1.f), 0.3f, 1e-4f);  // paper's gamma = 1, B = 30
}

namespace {
// Sum over a cubic lattice of spacing 1 of W(|x - offset|) at support h (in spacings), times
// the lattice volume 1: the density a lattice of unit-volume particles gives at that point.
double lattice_sum(int kind, float h, float ox, float oy, float oz) {
  double s = 0;
  const int n = int(h) + 2;
  for (int z = -n; z <= n; ++z)
    for (int y = -n; y <= n; ++y)
      for (int x = -n; x <= n; ++x) {
        float dx = x - ox, dy = y - oy, dz = z - oz;
        s += w_density(dx * dx + dy * dy + dz * dz, h, kind);
      }
  return s;
}
}  // namespace

// The property that makes the cubic spline the kernel for mixed scales (docs/physics.md):
// at h = 2 dx a lattice gives nearly the same sum wherever it is sampled, on a particle,
// between particles, or where a split child sits (dx/4 off each axis); the spiky kernel
// varies by 30% across the same points.
TEST(LatticeSum, CubicSplineIsNearlyIndependentOfWhereTheLatticeIsSampled) {
  const float offsets[][3] = {{0, 0, 0}, {0.25f, 0.25f, 0.25f}, {0.5f, 0.5f, 0.5f}, {0.5f, 0, 0}, {0.1f, 0.3f, 0.2f}};
  double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {0, 0, 0};
  const int kinds[3] = {kDensityCubic, kDensitySpiky, kDensityPoly6};
  for (int k = 0; k < 3; ++k)
    for (const auto& o : offsets) {
      double s = lattice_sum(kinds[k], 2.f, o[0], o[1], o[2]);
      lo[k] = std::min(lo[k], s), hi[k] = std::max(hi[k], s);
    }
  std::printf("lattice sums at h = 2 dx over 5 sample points: cubic %.4f-%.4f, spiky %.4f-%.4f, poly6 %.4f-%.4f\n",
              lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]);
  EXPECT_LT(hi[0] / lo[0] - 1, 0.005);
  EXPECT_GT(hi[1] / lo[1] - 1, 0.25);
  EXPECT_LT(hi[2] / lo[2] - 1, 0.03);
}

// Mixed-scale pairs: Eq. 6 averages both kernels; "larger_support" takes the larger one.
// Either way the pair weight is symmetric in i and j, so pair forces stay antisymmetric.
TEST(MixedKernel, AverageOrLargerSupportBothSymmetric) {
  const float hL = 0.04f, hH = 0.02f;
  for (float r : {0.001f, 0.01f, 0.019f, 0.03f, 0.039f}) {
    const float r2 = r * r;
    for (int kind : {int(kDensitySpiky), int(kDensityCubic)}) {
      EXPECT_EQ(w_density_avg(r2, hL, hH, kind), w_density_avg(r2, hH, hL, kind));
      EXPECT_FLOAT_EQ(w_density_avg(r2, hL, hH, kind), 0.5f * (w_density(r2, hL, kind) + w_density(r2, hH, kind)));
      const int big = kind | kMixedLargerSupport;
      EXPECT_EQ(w_density_avg(r2, hL, hH, big), w_density_avg(r2, hH, hL, big));
      EXPECT_EQ(w_density_avg(r2, hL, hH, big), w_density(r2, hL, kind));
      Vec3 d{r * 0.48f, r * 0.6f, r * 0.64f};
      Vec3 g1 = grad_pressure_avg(d, r, hL, hH, big), g2 = grad_pressure_avg(d * -1.f, r, hH, hL, big);
      EXPECT_EQ(g1.x, -g2.x);
      EXPECT_EQ(g1.y, -g2.y);
      Vec3 g = grad_pressure(d, r, hL, kind);
      EXPECT_EQ(g1.z, g.z);
      // Same-scale pairs are unaffected by the flag.
      EXPECT_EQ(w_density_avg(r2, hH, hH, big), w_density(r2, hH, kind));
    }
  }
}
