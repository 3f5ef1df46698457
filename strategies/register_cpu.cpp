// Built-in strategies on the CPU backend (OpenMP loops).
#include "core/exec/cpu_exec.h"
#include "strategies/builtin.h"
#include "strategies/register_all.h"

namespace sph {

void register_builtin_cpu(StrategyRegistry& r) { detail::register_builtin_for<CpuExec>(r); }

}  // namespace sph
