// Split criterion "turbulence_energy": the wavelet turbulence energy of Section 4.3.2
// (Eqs. 12-13, after Fujisawa et al. 2011). A low-resolution particle splits when its
// energy exceeds E^theta; a high-resolution particle may merge when its energy is below.
//
// Wavelet. The paper names the Mexican hat; its 2-D form (2 - q^2) e^{-q^2/2} does not
// have zero mean in 3-D (int (2 - q^2) e^{-q^2/2} d^3q = -sqrt(2 pi)^3 != 0), so it
// would respond to a uniform velocity. We use the 3-D Mexican hat, minus the Laplacian
// of the Gaussian in three dimensions,
//
//   psi(q) = (3 - q^2) e^{-q^2/2},  int_{R^3} psi(|q|) d^3q = 0,
//
// truncated at q = 3 (|psi(3)| = 6 e^{-4.5} ~ 0.07 of psi(0) = 3).
//
// Transform. Eq. 12 reads u^_i = 1/(sqrt(s) psi_sum) sum_j u_j psi(|x_i - x_j| / s)
// with psi_sum = sum_j psi(...). We use the well-posed form
//
//   v^_i = sum_j V_j psi(r_ij / s) (v_j - v_i) / sum_j V_j |psi(r_ij / s)|,
//   V_j = Lambda_j m_j / rho_j,   E_i = 1/2 |v^_i|^2   (J/kg, Eq. 13)
//
// over the fluid neighbours j (i included) with r_ij < max(h_i, h_j) and r_ij / s < 3:
//  - v_j - v_i instead of v_j: the discrete sum of a zero-mean wavelet is not exactly
//    zero on a finite, irregular or truncated neighbourhood, so sum_j V_j psi v_j leaks
//    v_i times that residual; subtracting v_i (which the continuous transform allows,
//    since psi has zero mean) makes a uniform flow give exactly E = 0, whatever the
//    sampling and at the free surface. The transform measures only the velocity detail.
//  - |psi| in the norm: psi_sum = sum_j psi is the discrete version of a zero integral,
//    so it is near zero (and of either sign) inside the fluid and the paper's quotient
//    blows up. sum_j V_j |psi| >= V_i psi(0) = 3 V_i > 0 can not be small, and it bounds
//    the transform: |v^_i| <= max_j |v_j - v_i|, so E stays finite for finite velocities.
//    The volumes V_j make the sum a quadrature, independent of the particle mass ratio
//    of the two scales and of blending (Lambda_j = 0: no contribution).
//  - no 1/sqrt(s): with it E would depend on the chosen scale and be in J/kg/m.
// The scale s = scale_factor * h_L, with h_L the level-0 support, is the same for both
// levels: a particle's energy then measures the same band of the velocity spectrum
// whether it is high or low resolution, so a split child does not jump over E^theta
// just because it is smaller.
#pragma once
#include <cstdio>
#include <cmath>
#include <cstdint>
#include <string>

#include "core/config/params.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"

namespace sph {

// 3-D Mexican hat of q^2.
SPH_HD SPH_INLINE float mexican_hat3(float q2) { return (3.f - q2) * expf(-0.5f * q2); }

// Turbulence energy E_i (Eqs. 12-13 in the form above). gather() sums a lane's share of
// the candidates (a team pass, Exec::for_each_team_dev), energy_of() turns the team's
// total into E_i; energy(i) does both in one lane for other functors; operator() writes
// it to P.energy.
struct TurbulenceEnergyPass {
  ParticleView P;
  GridView grids[2];
  SphConsts C;
  float inv_s;  // 1 / wavelet scale
  using Acc = TeamAcc<4>;  // sum_j V_j psi_ij (v_j - v_i), sum_j V_j |psi_ij|

  SPH_HD void gather(int i, RowSplit& rows, Acc& a) const {
    const Vec3 xi = P.pos[i], vi = P.vel[i];
    const float hi = P.h[i];
    const float inv_s2 = inv_s * inv_s;
    Vec3 num{};
    float den = 0.f;
    for_each_fluid_candidate(grids, C, xi, hi, rows, [&](uint32_t j) {
      float r2 = length2(xi - P.pos[j]);
      float hj = P.h[j];
      float hm = hi > hj ? hi : hj;
      if (r2 >= hm * hm) return;
      float q2 = r2 * inv_s2;
      if (q2 >= 9.f) return;  // psi support, q < 3
      float rhoj = P.rho[j];
      if (!(rhoj > 0.f)) return;
      float vol = P.blend[j] * P.mass[j] / rhoj;
      float psi = mexican_hat3(q2);
      num += (P.vel[j] - vi) * (vol * psi);
      den += vol * fabsf(psi);
    });
    a.v[0] = num.x;
    a.v[1] = num.y;
    a.v[2] = num.z;
    a.v[3] = den;
  }
  SPH_HD static float energy_of(const Acc& a) {
    if (!(a.v[3] > 0.f)) return 0.f;  // isolated particle that is not blended in yet
    Vec3 vh = Vec3{a.v[0], a.v[1], a.v[2]} / a.v[3];
    return 0.5f * length2(vh);
  }
  SPH_HD float energy(int i) const {
    Acc a{};
    RowSplit all;
    gather(i, all, a);
    return energy_of(a);
  }

  SPH_HD void operator()(int i) const { P.energy[i] = energy(i); }
};

// Wavelet scale s = scale_factor * h_L (level 0), as 1/s.
SPH_HD SPH_INLINE float turbulence_inv_scale(const SphConsts& C, float scale_factor) {
  return 1.f / (scale_factor * C.level_h[0]);
}

// The decision of the energy criteria (a team pass, Exec::for_each_team_dev): split a
// low-resolution particle above E^theta, merge a high-resolution one below it. With
// with_surface (the combined criterion) a split also needs the surface flag, and a
// high-resolution particle off the surface merges whatever its energy.
struct EnergySplitPass {
  TurbulenceEnergyPass e;
  int8_t* decision;
  float threshold;  // E^theta (J/kg)
  bool with_surface = false;
  using Acc = TurbulenceEnergyPass::Acc;

  SPH_HD void gather(int i, RowSplit& rows, Acc& a) const { e.gather(i, rows, a); }
  SPH_HD void finish(int i, const Acc& a) const {
    float E = TurbulenceEnergyPass::energy_of(a);
    e.P.energy[i] = E;
    int8_t d = kDecideNone;
    if (e.P.state[i] == kStateDefault) {
      const bool surf = !with_surface || e.P.surface[i] != 0;
      int8_t lv = e.P.level[i];
      if (lv == 0 && surf && E > threshold) d = kDecideSplit;
      else if (lv == 1 && (!surf || E < threshold)) d = kDecideMerge;
    }
    decision[i] = d;
  }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit all;
    gather(i, all, a);
    finish(i, a);
  }
};

// Parameters of the energy criteria (turbulence_energy and combined): E^theta in J/kg and
// the wavelet scale s as a fraction of h_L.
//
// threshold = "paper" is the paper's E^theta = 300 (Table 1) carried over by what it did
// rather than by its units, which its Eq. 12 leaves undefined: the threshold at which the
// paper's split-only scenario splits as many particles as the paper reports. Measured on
// the CPU backend (bench/RESULTS.md, eleventh session): scenes/paper/split_only.toml with
// threshold 1 J/kg and the default scale_factor ends at 2 s with 24,783 low- and 65,160
// high-resolution particles after 8,145 splits; the paper's ends with 28k and 65k, about
// 8.1k splits (from 35k where this scene starts from 32,768).
constexpr double kPaperEnergyThreshold = 1.0;  // J/kg

struct EnergyParams {
  float threshold, scale_factor;
  explicit EnergyParams(const Params& p)
      : threshold(read_threshold(p)),
        scale_factor(float(p.get_double_in("scale_factor", 0.5, 0.05, 2.0, true, false))) {}

 private:
  static float read_threshold(const Params& p) {
    if (p.is_string("threshold")) {
      const std::string v = p.get_string("threshold");
      if (v != "paper") {
        char paper[32];  // as written (1, not 1.000000)
        std::snprintf(paper, sizeof paper, "%g", kPaperEnergyThreshold);
        p.fail("threshold", "'" + v + "' is neither an energy E^theta in J/kg (a number above 0) nor \"paper\" (the "
                            "paper's E^theta = 300, carried over as " + paper + " J/kg; docs/physics.md)");
      }
      return float(kPaperEnergyThreshold);
    }
    return float(p.get_double_in("threshold", 0.02, 0.0, 1e6, true, true));
  }
};

template <class Exec>
class TurbulenceEnergy final : public SplitCriterion {
 public:
  static constexpr const char* kId = "turbulence_energy";

  explicit TurbulenceEnergy(const Params& p) : m_p(p) {}

  const char* id() const override { return kId; }
  bool needs_surface() const override { return false; }

  void decide(const StrategyContext& ctx) override {
    TurbulenceEnergyPass e{ctx.P, {ctx.grids[0], ctx.grids[1]}, ctx.C, turbulence_inv_scale(ctx.C, m_p.scale_factor)};
    EnergySplitPass f{e, ctx.decision, m_p.threshold};
    Exec::for_each_team_dev("split_turbulence_energy", ctx.live, ctx.capacity, ctx.lanes, f);
  }

  float threshold() const { return m_p.threshold; }
  float scale_factor() const { return m_p.scale_factor; }

 private:
  EnergyParams m_p;
};

}  // namespace sph
