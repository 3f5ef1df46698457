// Run-time backend choice: the same kernel bodies run as OpenMP loops (cpu) or CUDA
// kernels (cuda). "auto" picks CUDA when this build has it and a GPU is present.
#pragma once
#include <string>

namespace sph {

enum class Backend { Cpu, Cuda };

const char* backend_name(Backend b);
bool cuda_compiled();     // this build contains the CUDA backend
bool cuda_available();    // ...and at least one CUDA device is usable
std::string cuda_device_name();  // "" when none
// Marks the steps a profiler (ncu --profile-from-start off) should see: cudaProfilerStart
// / cudaProfilerStop on a CUDA build, nothing otherwise (scene_bench --profile).
void cuda_profiler_range(bool on);
// "cpu" | "cuda" | "auto"; throws ConfigError for anything else or for "cuda" without a GPU.
Backend resolve_backend(const std::string& choice);

namespace detail {
// The internal error of a host copy, event or synchronisation inside a step recorded
// into or replayed from a CUDA graph (both backends; where: "" or the CPU's note).
[[noreturn]] void throw_graph_violation(const char* what, const char* where);
}  // namespace detail

}  // namespace sph
