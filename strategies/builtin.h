// The built-in strategies, registered explicitly (no static initialisers, so nothing is
// lost when linking a static library):
//   surface   center_of_mass     Solenthaler and Gross 2011 centre-of-mass test
//   split     turbulence_energy  wavelet turbulence energy (Eqs. 12-13)
//             surface_only       surface flag alone
//             combined           surface and energy, as in the paper (Section 4.3)
//   blending  cfl_simplified     Eq. 7 blending with the Eq. 9-10 velocity limit
//             orthmann_kolb_2012 temporal blending of density and velocity (Orthmann and Kolb 2012)
// for the CPU backend and, in builds with CUDA, the CUDA backend.
#pragma once
#include "core/strategy/registry.h"

namespace sph {

// Idempotent: ids already present for a backend are skipped, so calling it twice (or
// after a plugin registered one of these ids) does not throw.
void register_builtin_strategies(StrategyRegistry& r);

// The per-backend halves (strategies/register_cpu.cpp, strategies/register_cuda.cu).
void register_builtin_cpu(StrategyRegistry& r);
#if defined(SPINDRIFT_HAVE_CUDA)
void register_builtin_cuda(StrategyRegistry& r);
#endif

}  // namespace sph
