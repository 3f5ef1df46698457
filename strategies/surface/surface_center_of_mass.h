// Surface detector "center_of_mass": the classic test of Solenthaler and Gross 2011
// ("Two-scale particle simulation", ACM TOG 30(4), Sec. 4), which the paper cites in
// Section 4.3.1 as the usual way to find surface particles. Inside the fluid the
// neighbours of a particle surround it evenly and their kernel-weighted centre of mass
// lies on the particle; at the free surface the neighbours sit on one side only and the
// centre of mass moves inwards:
//
//   xbar_i = sum_j m_j W(x_i - x_j, h_i) x_j / sum_j m_j W(x_i - x_j, h_i)
//   surface_i = |x_i - xbar_i| > threshold * h_i   or   n_i < min_neighbors
//
// over the fluid neighbours j != i with |x_i - x_j| < max(h_i, h_j) (Section 4.1), with
// W the poly6 kernel averaged over both supports (Eq. 6) so that a mixed-scale pair is
// weighted alike from both sides. The sum is accumulated in coordinates relative to x_i
// (sum_j w_j (x_j - x_i) / sum_j w_j), which is the same value without the float
// cancellation of large absolute positions. A particle with fewer than min_neighbors
// neighbours (a splash droplet, a thin sheet) is a surface particle whatever its centre
// of mass says. Boundary particles are not counted: as in Solenthaler and Gross, fluid
// touching a wall is treated as surface-like only through the count test.
#pragma once
#include <cstdint>

#include "core/config/params.h"
#include "core/physics/kernels.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"

namespace sph {

struct CenterOfMassPass {
  ParticleView P;
  GridView grids[2];
  SphConsts C;
  float threshold;    // fraction of h_i
  int min_neighbors;  // fewer neighbours than this: surface

  using Acc = TeamAcc<5>;  // sum_j w_j (x_j - x_i), sum_j w_j, neighbour count

  // A team pass (Exec::for_each_team_dev): a lane's share of the candidates.
  SPH_HD void gather(int i, RowSplit& rows, Acc& a) const {
    const Vec3 xi = P.pos[i];
    const float hi = P.h[i];
    Vec3 off{};       // sum_j w_j (x_j - x_i)
    float wsum = 0.f;  // sum_j w_j
    int nb = 0;
    for_each_fluid_candidate(grids, C, xi, hi, rows, [&](uint32_t j) {
      if (int(j) == i) return;
      Vec3 d = P.pos[j] - xi;
      float r2 = length2(d);
      float hj = P.h[j];
      float hm = hi > hj ? hi : hj;
      if (r2 >= hm * hm) return;
      float w = P.mass[j] * w_poly6_avg(r2, hi, hj);
      off += d * w;
      wsum += w;
      ++nb;
    });
    a.v[0] = off.x;
    a.v[1] = off.y;
    a.v[2] = off.z;
    a.v[3] = wsum;
    a.v[4] = float(nb);
  }
  SPH_HD void finish(int i, const Acc& a) const {
    const float hi = P.h[i];
    const float wsum = a.v[3];
    bool surface = int(a.v[4] + 0.5f) < min_neighbors;
    if (!surface && wsum > 0.f) {
      Vec3 dc = Vec3{a.v[0], a.v[1], a.v[2]} / wsum;  // xbar_i - x_i
      float lim = threshold * hi;
      surface = length2(dc) > lim * lim;
    }
    // nb >= min_neighbors with wsum == 0 (all neighbours exactly on the support edge):
    // nothing pulls the centre of mass away, keep the particle as interior.
    P.surface[i] = surface ? int8_t(1) : int8_t(0);
  }
  SPH_HD void operator()(int i) const {
    Acc a{};
    RowSplit all;
    gather(i, all, a);
    finish(i, a);
  }
};

template <class Exec>
class CenterOfMass final : public SurfaceDetector {
 public:
  static constexpr const char* kId = "center_of_mass";

  explicit CenterOfMass(const Params& p)
      : m_threshold(float(p.get_double_in("threshold", 0.1, 0.0, 1.0, true, true))),
        m_min_neighbors(int(p.get_int_in("min_neighbors", 10, 0, 200))) {}

  const char* id() const override { return kId; }

  void detect(const StrategyContext& ctx) override {
    CenterOfMassPass f{ctx.P, {ctx.grids[0], ctx.grids[1]}, ctx.C, m_threshold, m_min_neighbors};
    Exec::for_each_team_dev("surface_center_of_mass", ctx.live, ctx.capacity, ctx.lanes, f);
  }

  float threshold() const { return m_threshold; }
  int min_neighbors() const { return m_min_neighbors; }

 private:
  float m_threshold;
  int m_min_neighbors;
};

}  // namespace sph
