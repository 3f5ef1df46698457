// Split criterion "surface_only": the surface test of Section 4.3.1 alone. Low-resolution
// surface particles split, high-resolution particles that are no longer at the surface
// may merge; particles being blended in or out (state insert/delete) are left alone.
// Needs the surface detector; writes no energy (P.energy = 0, the score of "no score").
#pragma once
#include <cstdint>

#include "core/config/params.h"
#include "core/physics/sph_passes.h"
#include "core/strategy/strategy.h"

namespace sph {

struct SurfaceOnlyPass {
  ParticleView P;
  int8_t* decision;

  SPH_HD void operator()(int i) const {
    int8_t d = kDecideNone;
    if (P.state[i] == kStateDefault) {
      bool surf = P.surface[i] != 0;
      int8_t lv = P.level[i];
      if (lv == 0 && surf) d = kDecideSplit;
      else if (lv == 1 && !surf) d = kDecideMerge;
    }
    P.energy[i] = 0.f;
    decision[i] = d;
  }
};

template <class Exec>
class SurfaceOnly final : public SplitCriterion {
 public:
  static constexpr const char* kId = "surface_only";

  explicit SurfaceOnly(const Params& /*p: no parameters besides type*/) {}

  const char* id() const override { return kId; }
  bool needs_surface() const override { return true; }

  void decide(const StrategyContext& ctx) override {
    SurfaceOnlyPass f{ctx.P, ctx.decision};
    Exec::for_each_dev("split_surface_only", ctx.live, ctx.capacity, f);
  }
};

}  // namespace sph
