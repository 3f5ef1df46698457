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

INSTANTIATE_TEST_SUITE_P(Supports, KernelSupport, ::testing::Values(0.01f, 0.0486f, 0.5f, 2.0f));

TEST(Tait, PressureAtRestIsZeroAndGrowsWithCompression) {
  EXPECT_FLOAT_EQ(tait_pressure(1000.f, 1000.f, 1e5f, 7.f), 0.f);
  EXPECT_EQ(tait_pressure(990.f, 1000.f, 1e5f, 7.f), 0.f);  // clamped in expansion
  float p1 = tait_pressure(1010.f, 1000.f, 1e5f, 7.f);
  EXPECT_NEAR(p1, 1e5 * (std::pow(1.01, 7) - 1), 5.0);
  EXPECT_NEAR(tait_pressure(1010.f, 1000.f, 30.f, 1.f), 0.3f, 1e-4f);  // paper's gamma = 1, B = 30
}
