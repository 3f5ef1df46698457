// Registers every built-in strategy for one backend; included by register_cpu.cpp
// (CpuExec) and register_cuda.cu (CudaExec) so that both list the same ids. An id that is
// already registered for the backend is skipped (register_builtin_strategies is
// idempotent).
#pragma once
#include <memory>

#include "core/strategy/registry.h"
#include "strategies/blending/blend_cfl_simplified.h"
#include "strategies/blending/blend_orthmann_kolb_2012.h"
#include "strategies/split/split_combined.h"
#include "strategies/split/split_surface_only.h"
#include "strategies/split/split_turbulence_energy.h"
#include "strategies/surface/surface_center_of_mass.h"

namespace sph::detail {

template <class Exec>
void register_builtin_for(StrategyRegistry& r) {
  constexpr Backend B = Exec::backend;
  using K = StrategyKind;
  if (!r.has(K::Surface, CenterOfMass<Exec>::kId, B))
    r.add_surface(CenterOfMass<Exec>::kId, B, [](const Params& p) { return std::make_unique<CenterOfMass<Exec>>(p); });
  if (!r.has(K::Split, TurbulenceEnergy<Exec>::kId, B))
    r.add_split(TurbulenceEnergy<Exec>::kId, B,
                [](const Params& p) { return std::make_unique<TurbulenceEnergy<Exec>>(p); });
  if (!r.has(K::Split, SurfaceOnly<Exec>::kId, B))
    r.add_split(SurfaceOnly<Exec>::kId, B, [](const Params& p) { return std::make_unique<SurfaceOnly<Exec>>(p); });
  if (!r.has(K::Split, CombinedSplit<Exec>::kId, B))
    r.add_split(CombinedSplit<Exec>::kId, B, [](const Params& p) { return std::make_unique<CombinedSplit<Exec>>(p); });
  if (!r.has(K::Blending, CflSimplified<Exec>::kId, B))
    r.add_blending(CflSimplified<Exec>::kId, B,
                   [](const Params& p) { return std::make_unique<CflSimplified<Exec>>(p); });
  if (!r.has(K::Blending, OrthmannKolb2012<Exec>::kId, B))
    r.add_blending(OrthmannKolb2012<Exec>::kId, B,
                   [](const Params& p) { return std::make_unique<OrthmannKolb2012<Exec>>(p); });
}

}  // namespace sph::detail
