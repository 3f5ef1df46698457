// An optional tally of the work a step submits to a backend: every kernel launch, copy,
// fill, sort and scan, by name (scene_bench --launches). Off (a null hook) by default;
// both backends call it whether or not a launch is replayed from a CUDA graph, so that
// it counts what a step contains. A CUB sort or scan counts once here although CUB runs
// several kernels for it; the radix sort's result copy (CUDA, where CUB's last pass
// leaves the result in the input arrays) is counted on launched steps only. Host code
// only: the backends call it before they launch. The hook lives in the engine
// (core/exec/backend.cpp), not in an inline function, so that a plugin's launches (its
// own CpuExec / CudaExec instantiations, built with hidden inline functions) reach the
// same hook as the engine's and are counted too.
#pragma once

namespace sph {

using LaunchHook = void (*)(const char* what);
// The process's hook (nullptr: no tally). Set it while no step runs.
LaunchHook& launch_hook();
inline void tally_launch(const char* what) {
  if (LaunchHook h = launch_hook()) h(what);
}

}  // namespace sph
