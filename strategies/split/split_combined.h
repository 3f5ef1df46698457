// Split criterion "combined": what the paper does (Section 4.3). Surface regions are
// kept at high resolution, but "splitting operations are restricted by the turbulent
// energy of a particle, while merging is enforced for particles with low turbulent
// energy":
//   level 0, default: split  if surface_i and E_i > E^theta
//   level 1, default: merge  if not surface_i or E_i < E^theta
// with E_i the wavelet turbulence energy of split_turbulence_energy.h (same parameters
// threshold and scale_factor, same defaults). Needs the surface detector.
#pragma once
#include <cstdint>

#include "core/config/params.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"
#include "strategies/split/split_turbulence_energy.h"

namespace sph {

template <class Exec>
class CombinedSplit final : public SplitCriterion {
 public:
  static constexpr const char* kId = "combined";

  explicit CombinedSplit(const Params& p) : m_p(p) {}

  const char* id() const override { return kId; }
  bool needs_surface() const override { return true; }

  void decide(const StrategyContext& ctx) override {
    TurbulenceEnergyPass e{ctx.P, {ctx.grids[0], ctx.grids[1]}, ctx.C, turbulence_inv_scale(ctx.C, m_p.scale_factor)};
    EnergySplitPass f{e, ctx.decision, m_p.threshold, true};  // surface and energy
    Exec::for_each_team_dev("split_combined", ctx.live, ctx.capacity, ctx.lanes, f);
  }

  float threshold() const { return m_p.threshold; }
  float scale_factor() const { return m_p.scale_factor; }

 private:
  EnergyParams m_p;
};

}  // namespace sph
