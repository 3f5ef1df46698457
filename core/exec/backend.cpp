#include "core/exec/backend.h"

#include "core/base/error.h"
#include "core/exec/cpu_exec.h"
#include "core/exec/launch_tally.h"

namespace sph {

#if !defined(SPINDRIFT_HAVE_CUDA)
bool cuda_compiled() { return false; }
bool cuda_available() { return false; }
std::string cuda_device_name() { return {}; }
void cuda_profiler_range(bool) {}
#endif

LaunchHook& launch_hook() {
  static LaunchHook h = nullptr;
  return h;
}

namespace detail {
CpuGraph*& cpu_recording() {
  thread_local CpuGraph* g = nullptr;
  return g;
}
bool& cpu_replaying() {
  thread_local bool on = false;
  return on;
}
void throw_graph_violation(const char* what, const char* where) {
  throw DeviceError(std::string("internal error: ") + what + " inside a step recorded into or replayed from a CUDA graph" +
                    where +
                    "; a strategy's per-step hook reads or writes the host. Set performance.cuda_graphs = false, or "
                    "make the strategy's graph_safe() return false");
}
void cpu_replay_violation(const char* what) {
  delete cpu_recording();
  cpu_recording() = nullptr;
  cpu_replaying() = false;
  throw_graph_violation(what, " (emulated on the CPU backend)");
}
}  // namespace detail

const char* backend_name(Backend b) { return b == Backend::Cuda ? "cuda" : "cpu"; }

Backend resolve_backend(const std::string& choice) {
  if (choice == "cpu") return Backend::Cpu;
  if (choice == "cuda") {
    if (!cuda_compiled())
      throw ConfigError("--backend cuda: this build has no CUDA backend (nvcc was not found at configure time); "
                        "use --backend cpu or rebuild with the CUDA toolkit");
    if (!cuda_available())
      throw ConfigError("--backend cuda: no usable CUDA device found; use --backend cpu or --backend auto");
    return Backend::Cuda;
  }
  if (choice == "auto") return cuda_available() ? Backend::Cuda : Backend::Cpu;
  throw ConfigError("--backend '" + choice + "': expected cpu, cuda or auto");
}

}  // namespace sph
