// Blending scheme "orthmann_kolb_2012": temporal blending after Orthmann and Kolb,
// "Temporal Blending for Adaptive SPH", Computer Graphics Forum 31(8), 2012, the full
// scheme that the paper (Section 4.2.1) simplified into Eqs. 7-10.
//
// During a transition the replaced particles (a split parent, or the eight of a merge;
// state delete) and their replacements (state insert) coexist for 1 / dLambda steps. As
// in the simplified scheme every neighbour contribution to density and forces is weighted
// by Lambda_j (Eq. 8) and Lambda follows Eq. 7 (both done by the core passes). On top of
// that, the quantities the particles in transition see are interpolated in time between
// the old configuration O (every particle not in state insert) and the new configuration
// N (every particle not in state delete), instead of being read off the half-built mixed
// sampling of Eq. 8. Written here as used (the published paper was not at hand while
// writing this; the choices below are ours and are documented in docs/physics.md,
// "Temporal blending (orthmann_kolb_2012)"):
//
//  (OK1) old-configuration density at x_i, a Shepard interpolation of the densities of O
//        (the interpolated quantity of Orthmann and Kolb, not a kernel sum with the small
//        support of a child, which under-counts the coarse sampling):
//          rho~_O(x_i) = sum_{j in O} m_j W_ij / sum_{j in O} (m_j / rho_j) W_ij
//        with W_ij the kernel of the density pass (Eq. 6 averaged, or with
//        physics.mixed_kernel = "gather" the own kernel of the support the density pass
//        gave i, StrategyContext::support), walls counted with volume psi_b and density
//        rho0 (Akinci et al. 2012). Where no old particle is in reach, the value stored
//        at creation is kept: the parent's density (split, Copy policy) or the mean of the
//        eight (merge, Average policy; the eight have equal mass, so that is the
//        mass-weighted mean).
//  (OK2) new-configuration density at x_i, the kernel sum of Eqs. 4, 6 over N with full
//        weights (including i itself):   rho_N(x_i) = sum_{j in N} m_j W_ij + walls.
//  (OK3) a particle in state insert uses, for its pressure (Tait, Eq. 5) and in the force
//        pass, the temporally blended density
//          rho_i = (1 - Lambda_i) rho~_O(x_i) + Lambda_i rho_N(x_i).
//  (OK4) a particle in state delete belongs to the old configuration and uses its
//        kernel sum over O (weights 1):       rho_i = sum_{j in O} m_j W_ij + walls,
//        so that its pressure does not collapse while its own Lambda fades.
//  (OK5) the velocity of a particle in state insert relaxes towards the Shepard
//        interpolation of the old velocity field, weighted by how far the blend has to go:
//          v_i <- v_i + beta (1 - Lambda_i) (v~_O(x_i) - v_i),
//          v~_O(x_i) = sum_{j in O} (m_j / rho_j) v_j W_ij / sum_{j in O} (m_j / rho_j) W_ij,
//        with beta = velocity_blend (1: the new particle moves with the old flow at the
//        start of the interval and on its own at the end; 0: off). It runs after the
//        density pass: the force pass reads the particle's own blended velocity
//        (P.vel), while its neighbours read the velocities packed before this pass
//        (NeighborPack::velw), the old ones of any insert neighbour.
// Default particles are untouched (for them Eq. 8 already is the linear blend of rho_O
// and rho_N, because parent and children carry Lambda_parent = 1 - Lambda_child).
//
// Parameters ([strategies.blending], all optional, unknown keys are errors):
//   blend_steps     length of the blend interval in steps (integer >= 1): dLambda = 1/steps
//   blend_time      length in seconds (> 0, at least one step): dLambda = dt / blend_time
//                   (at most one of the two; neither: adaptivity.delta_lambda)
//   velocity_blend  beta of (OK5), in [0, 1]; default 1
//   alpha           Eq. 9-10 velocity limit; default 0 (off: Orthmann and Kolb have none)
//
// Per-particle state (registered, so sorts, splits and merges carry it):
//   ok_rho_old  F32  rho~_O of the last step (insert) or the particle's density (others);
//                    Copy on split, Average on merge: the creation value of (OK1)
//   ok_rho_new  F32  scratch: the blended density of this step (pass 1 -> pass 2)
// Cost: two extra passes per step over the live particles; only particles in transition
// do a neighbour loop (one loop for OK1, OK2, OK4 and OK5 together), shared among the
// lanes of a team (kOkBlendLanesCuda on the CUDA backend).
#pragma once
#include <cstdio>
#include <cstdint>
#include <string>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/physics/kernels.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"

namespace sph {

// Pass 1: for particles in transition, the blended density (into rho_out) and, for
// insert particles, the relaxed velocity. Reads rho and vel of old-configuration
// particles only and writes vel of insert particles only, and P.rho not at all, so the
// pass has no read-write race.
struct OkBlendPass {
  ParticleView P;
  GridView grids[2];
  BoundaryView bnd;
  SphConsts C;
  float* rho_old;  // ok_rho_old
  float* rho_out;  // ok_rho_new
  float beta;      // velocity_blend
  const Vec4* support;  // (x, h) of the density pass: h is the "gather" support where used

  // A team pass (Exec::for_each_team_dev): each lane sums its share of every row's
  // candidates (RowSplit), finish() (lane 0) turns the team's sums into the blended
  // density. Only particles in transition have a neighbour loop, so the kernel takes as
  // long as the longest such walk (a coarse parent walks the 125 cells of the fine grid
  // besides its own 27), which the lanes of a team share.
  using Acc = TeamAcc<8>;  // sum over O, sum over N, Shepard denominator, v~_O sum (3), walls (2)
  SPH_HD void gather(int i, RowSplit& rows, Acc& a) const {
    if (P.state[i] == kStateDefault) return;
    // support holds the packed (x, h) of every particle (NeighborPack::posh, the same
    // floats as P.pos), read as one 16-byte load per candidate; nothing writes it here.
    const Vec4 xhi = load4(support, uint32_t(i));
    const Vec3 xi = xyz(xhi);
    // The supports the density pass used: with "gather" densities each particle's own
    // (h_L for a fine particle next to coarse ones), so that OK1, OK2 and OK4 are the
    // sums the density pass makes, only split between the two configurations.
    const float hi = xhi.w;
    float sum_o = 0.f, sum_n = 0.f;  // kernel sums over O and N (OK1 numerator, OK2, OK4)
    float den_o = 0.f;               // Shepard denominator of rho~_O and v~_O (OK1, OK5)
    Vec3 vel_o{};                    // Shepard numerator of v~_O (OK5)
    for_each_fluid_candidate(grids, C, xi, hi, rows, [&](uint32_t j) {
      const Vec4 xj = load4(support, j);
      Vec3 d = xi - xyz(xj);
      float r2 = length2(d);
      float hj = xj.w;
      float hm = hi > hj ? hi : hj;
      if (r2 >= hm * hm) return;
      const float mw = P.mass[j] * w_density_sum(r2, hi, hj, C.density_kernel);
      const int8_t sj = P.state[j];
      if (sj != kStateInsert) {  // j in O
        sum_o += mw;
        float vw = mw / P.rho[j];
        den_o += vw;
        vel_o += P.vel[j] * vw;
      }
      if (sj != kStateDelete) sum_n += mw;  // j in N
    });
    const BoundaryLevel& B = bnd.level[P.level[i]];
    const float psi = B.psi;
    float wall = 0.f, wall_v = 0.f;
    B.grid.for_each_candidate(xi, hi, rows, [&](uint32_t b) {
      float r2 = length2(xi - B.pos[b]);
      if (r2 < hi * hi) {
        float w = psi * w_density(r2, hi, C.density_kernel);
        wall += C.rho0 * w;
        wall_v += w;
      }
    });
    a.v[0] = sum_o;
    a.v[1] = sum_n;
    a.v[2] = den_o;
    a.v[3] = vel_o.x;
    a.v[4] = vel_o.y;
    a.v[5] = vel_o.z;
    a.v[6] = wall;
    a.v[7] = wall_v;
  }
  SPH_HD void finish(int i, const Acc& a) const {
    const int8_t si = P.state[i];
    if (si == kStateDefault) return;
    const float sum_o = a.v[0], sum_n = a.v[1], den_o = a.v[2], wall = a.v[6], wall_v = a.v[7];
    const Vec3 vel_o{a.v[3], a.v[4], a.v[5]};
    float rho;
    if (si == kStateDelete) {
      rho = sum_o + wall;  // (OK4)
    } else {
      float lam = P.blend[i];
      float ro = rho_old[i];
      if (den_o > 0.f) {
        ro = (sum_o + wall) / (den_o + wall_v);  // (OK1)
        if (beta > 0.f) {                        // (OK5); walls have zero velocity
          Vec3 vo = vel_o / (den_o + wall_v);
          P.vel[i] = P.vel[i] + (vo - P.vel[i]) * (beta * (1.f - lam));
        }
      }
      rho_old[i] = ro;
      rho = (1.f - lam) * ro + lam * (sum_n + wall);  // (OK3)
    }
    rho_out[i] = rho;
  }
};

// Lanes of the blend pass's teams on the CUDA backend: a warp per particle, since only the
// few particles in transition have work and the pass takes as long as the slowest of them
// (H100, split_merge at decide_interval 25, ms/step: 0.400 with one thread per particle,
// 0.341 with 8 lanes (the pass 55 us), 0.336 with 32 (51 us); whole rows per lane instead
// of a share of every row's candidates took the pass to 102 us). What is left is the
// walk's chain of dependent loads, row after row. The CPU backend keeps the world's
// lanes: one there, which sums in the order of the one-thread pass.
constexpr int kOkBlendLanesCuda = 32;

// Pass 2: particles in transition take the blended density and its Tait pressure (Eq. 5);
// default particles record their density as the creation value of future children.
struct OkCommitPass {
  ParticleView P;
  SphConsts C;
  float* rho_old;
  const float* rho_in;
  SPH_HD void operator()(int i) const {
    if (P.state[i] == kStateDefault) {
      rho_old[i] = P.rho[i];
      return;
    }
    float rho = rho_in[i] > 1e-3f * C.rho0 ? rho_in[i] : 1e-3f * C.rho0;  // as DensityPass
    P.rho[i] = rho;
    P.p[i] = tait_pressure(rho, C.rho0, C.B, C.gamma);
  }
};

template <class Exec>
class OrthmannKolb2012 final : public BlendingScheme {
 public:
  static constexpr const char* kId = "orthmann_kolb_2012";

  explicit OrthmannKolb2012(const Params& p)
      : m_steps(p.has("blend_steps") ? p.get_int_in("blend_steps", std::nullopt, 1, 1000000) : 0),
        m_time(p.has("blend_time") ? p.get_double_in("blend_time", std::nullopt, 0.0, 1e6, true, false) : 0.0),
        m_beta(float(p.get_double_in("velocity_blend", 1.0, 0.0, 1.0))),
        m_alpha(float(p.get_double_in("alpha", 0.0, 0.0, 1.0))),
        m_time_key(p.key_path("blend_time")),
        m_time_loc(p.loc("blend_time").str()) {
    if (m_steps > 0 && m_time > 0.0)
      p.fail("blend_time", "give the blend interval either as blend_steps or as blend_time, not both");
  }

  const char* id() const override { return kId; }

  void register_fields(FieldRegistrar& r) override {
    m_rho_old = r.add(FieldDesc{"ok_rho_old", FieldType::F32, SplitPolicy::Copy, MergePolicy::Average});
    m_rho_new = r.add(FieldDesc{"ok_rho_new", FieldType::F32, SplitPolicy::Zero, MergePolicy::Zero});
  }

  void configure(SphConsts& C, float& delta_lambda) override {
    if (m_steps > 0) delta_lambda = float(1.0 / double(m_steps));
    if (m_time > 0.0) {
      double dl = double(C.dt) / m_time;
      if (!(dl <= 1.0))
      {
        char buf[160];
        std::snprintf(buf, sizeof(buf), "blend_time = %g s is shorter than one step (dt = %g s)", m_time, double(C.dt));
        throw ConfigError(m_time_loc + ": key '" + m_time_key + "': " + buf +
                          "; raise blend_time to at least dt, or give the blend as blend_steps instead");
      }
      delta_lambda = float(dl);
    }
    C.vel_alpha = m_alpha;
  }

  void after_density(const StrategyContext& c) override {
    if (m_rho_old < 0) return;  // fields not registered (not inside a world)
    float* ro = c.field<float>(m_rho_old);
    float* rn = c.field<float>(m_rho_new);
    if (!c.support) throw std::logic_error("orthmann_kolb_2012: after_density needs StrategyContext::support");
    OkBlendPass blend{c.P, {c.grids[0], c.grids[1]}, c.bnd, c.C, ro, rn, m_beta, c.support};
    const int lanes = Exec::backend == Backend::Cuda ? kOkBlendLanesCuda : c.lanes;
    Exec::for_each_team_dev("ok blend", c.live, c.capacity, lanes, blend);
    OkCommitPass commit{c.P, c.C, ro, rn};
    Exec::for_each_dev("ok commit", c.live, c.capacity, commit);
  }

  // after_density launches two passes with the same arguments every step.
  bool graph_safe() const override { return true; }
  bool has_step_hook() const override { return false; }  // all its work is in after_density()

  int64_t blend_steps() const { return m_steps; }
  double blend_time() const { return m_time; }
  float velocity_blend() const { return m_beta; }
  float alpha() const { return m_alpha; }

 private:
  int64_t m_steps;
  double m_time;
  float m_beta;
  float m_alpha;
  std::string m_time_key, m_time_loc;
  int m_rho_old = -1, m_rho_new = -1;
};

}  // namespace sph
