// An out-of-tree plugin: split criterion "slab" refines the low-resolution particles
// below a height (parameter y_max) and never merges. CPU path only.
#include <memory>

#include "core/exec/cpu_exec.h"
#include "plugins/sdk/spindrift_plugin.h"

namespace {
struct SlabPass {
  sph::ParticleView P;
  int8_t* decision;
  float y_max;
  void operator()(int i) const {
    P.energy[i] = 0.f;
    decision[i] = P.level[i] == 0 && P.state[i] == sph::kStateDefault && P.pos[i].y < y_max ? sph::kDecideSplit
                                                                                              : sph::kDecideNone;
  }
};
class Slab final : public sph::SplitCriterion {
 public:
  explicit Slab(const sph::Params& p) : m_y(float(p.get_double("y_max", 0.05))) {}
  const char* id() const override { return "slab"; }
  bool needs_surface() const override { return false; }
  void decide(const sph::StrategyContext& ctx) override {
    sph::CpuExec::for_each_dev("slab", ctx.live, ctx.capacity, SlabPass{ctx.P, ctx.decision, m_y});
  }

 private:
  float m_y;
};
void reg(sph::PluginRegistrar& r) {
  r.add_split("slab", sph::Backend::Cpu, [](const sph::Params& p) { return std::make_unique<Slab>(p); });
}
}  // namespace

SPINDRIFT_PLUGIN("slab", "0.1", reg)
