// Blending scheme "cfl_simplified": the paper's own scheme (Section 4.2.1). Particles
// fade in and out with a constant blend increment per step (Eq. 7: Lambda += dLambda
// in state insert, -= dLambda in state delete; contributions weighted by Lambda_j as in
// Eq. 8), and instead of Orthmann and Kolb's extra blending work, every particle's speed
// is limited by the CFL-like bound of Eq. 9, |v| <= alpha h / dt, applied by clamping
// the speed after the velocity update (Eq. 10). Both are done by the core passes
// (IntegratePass); this scheme only sets their constants:
//   delta_lambda  Eq. 7 increment; default: the value configure() is given
//                 (adaptivity.delta_lambda); range (0, 1]
//   alpha         Eq. 9 constant; default 0.5; range (0, 1]; written to C.vel_alpha
#pragma once
#include "core/config/params.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"

namespace sph {

template <class Exec>
class CflSimplified final : public BlendingScheme {
 public:
  static constexpr const char* kId = "cfl_simplified";

  explicit CflSimplified(const Params& p)
      : m_has_delta_lambda(p.has("delta_lambda")),
        m_delta_lambda(m_has_delta_lambda ? float(p.get_double_in("delta_lambda", std::nullopt, 0.0, 1.0, true, false))
                                          : 0.f),
        m_alpha(float(p.get_double_in("alpha", 0.5, 0.0, 1.0, true, false))) {}

  const char* id() const override { return kId; }
  bool changes_density() const override { return false; }  // no after_density hook
  bool graph_safe() const override { return true; }          // no per-step hooks at all
  bool has_step_hook() const override { return false; }

  void configure(SphConsts& C, float& delta_lambda) override {
    if (m_has_delta_lambda) delta_lambda = m_delta_lambda;
    C.vel_alpha = m_alpha;
  }

  float alpha() const { return m_alpha; }

 private:
  bool m_has_delta_lambda;
  float m_delta_lambda;
  float m_alpha;
};

}  // namespace sph
