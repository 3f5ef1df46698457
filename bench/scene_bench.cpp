// Scene benchmark: ms/step, particle-steps/s and per-phase times for a scene on one
// backend. Usage: scene_bench SCENE.toml [--backend cpu|cuda] [--steps N] [--set k=v]...
// [--memory] (the device bytes by buffer) [--launches] (the launches, copies and fills of a step,
// by name, counted as core/exec/launch_tally.h does) [--profile] (only the timed steps inside
// cudaProfilerStart/Stop, for `ncu --profile-from-start off`).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/exec/launch_tally.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"

using namespace sph;

int main(int argc, char** argv) {
  register_builtin_strategies(StrategyRegistry::global());
  if (argc < 2) {
    std::fprintf(stderr, "usage: scene_bench SCENE.toml [--backend cpu|cuda|auto] [--steps N] [--warmup N] [--set k=v]... [--memory] [--launches] [--profile]\n");
    return 2;
  }
  std::string scene_path = argv[1], backend = "auto";
  int steps = 200, warmup = 20;
  bool memory = false, launches = false, profile = false;
  std::vector<std::string> sets;
  for (int a = 2; a < argc; ++a) {
    std::string s = argv[a];
    if (s == "--backend" && a + 1 < argc) backend = argv[++a];
    else if (s == "--steps" && a + 1 < argc) steps = std::atoi(argv[++a]);
    else if (s == "--warmup" && a + 1 < argc) warmup = std::atoi(argv[++a]);
    else if (s == "--set" && a + 1 < argc) sets.push_back(argv[++a]);
    else if (s == "--memory") memory = true;
    else if (s == "--launches") launches = true;
    else if (s == "--profile") profile = true;
    else { std::fprintf(stderr, "unknown argument %s\n", s.c_str()); return 2; }
  }
  if (steps < 1 || warmup < 0) {
    std::fprintf(stderr, "--steps must be at least 1 and --warmup at least 0 (got %d and %d)\n", steps, warmup);
    return 2;
  }
  try {
    SceneConfig sc = load_scene(scene_path, sets);
    Backend b = resolve_backend(backend);
    auto w = World::create(sc, b);
    sc.root.finish();  // a misspelt --set key is an error, not a silently ignored option
    std::string dev = b == Backend::Cuda ? cuda_device_name() : "cpu";
    for (int k = 0; k < warmup; ++k) w->step();  // warm-up (and, for adaptive scenes, time to split)
    w->sync();
    // Whole steps, no per-phase synchronisation.
    profile = profile && b == Backend::Cuda;  // a CPU run has nothing for ncu to see
    if (profile) cuda_profiler_range(true);
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < steps; ++k) w->step();
    w->sync();
    if (profile) cuda_profiler_range(false);
    double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    WorldStats st = w->stats();
    const World::GraphCounts gc = w->graph_counts();
    // Per-phase, with a synchronisation after each phase.
    w->set_timing(true);
    int phase_steps = std::max(10, steps / 4);
    for (int k = 0; k < phase_steps; ++k) w->step();
    PhaseTimes p = w->phase_times();
    w->set_timing(false);
    // --launches: what the next steps submit, by name (a CUB sort or scan counts once).
    static std::map<std::string, long long> tally;
    int tally_steps = 0;
    if (launches) {
      tally_steps = std::max(10, steps / 4);
      launch_hook() = [](const char* what) { ++tally[what]; };
      for (int k = 0; k < tally_steps; ++k) w->step();
      w->sync();
      launch_hook() = nullptr;
    }
    double ms = total / steps;
    std::printf("scene %s  backend %s  device %s\n", scene_path.c_str(), backend_name(b), dev.c_str());
    std::printf("particles %lld  avg neighbours %.1f  dt %.3g s\n", (long long)st.count, st.avg_neighbors, sc.dt);
    // World::device_bytes(): every particle field, work array, grid and boundary set.
    std::printf("device bytes ~%zu MB: %.0f B per particle of capacity %zu, %.0f B per live particle\n",
                w->device_bytes() >> 20, double(w->device_bytes()) / double(w->capacity()), w->capacity(),
                double(w->device_bytes()) / double(std::max<int64_t>(st.count, 1)));
    if (memory) {  // --memory: where the device bytes go, largest first
      auto parts = w->device_bytes_by_buffer();
      std::stable_sort(parts.begin(), parts.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
      for (const auto& [name, bytes] : parts)
        if (bytes > 0)
          std::printf("  %-32s %10.2f MB  %6.1f B per particle of capacity\n", name.c_str(), double(bytes) / 1048576.0,
                      double(bytes) / double(w->capacity()));
    }
    if (launches) {
      std::vector<std::pair<std::string, long long>> rows(tally.begin(), tally.end());
      std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
      long long all = 0;
      for (const auto& r : rows) all += r.second;
      std::printf("launches per step %.2f (kernels, copies, fills, CUB calls; mean of %d steps)\n",
                  double(all) / tally_steps, tally_steps);
      for (const auto& [name, c] : rows) std::printf("  %-40s %8.2f\n", name.c_str(), double(c) / tally_steps);
    }
    std::printf("ms/step %.4f  particle-steps/s %.3e  (%d steps)\n", ms, st.count / (ms * 1e-3), steps);
    if (b == Backend::Cuda)
      std::printf("cuda graphs (warm-up and timed steps): %lld recorded, %lld replayed, %lld steps launched directly\n",
                  (long long)gc.recorded, (long long)gc.replayed, (long long)(warmup + steps - gc.recorded - gc.replayed));
    const World::StagedCounts sc_tiles = w->staged_counts();
    if (sc_tiles.staged + sc_tiles.searched > 0)
      std::printf("staged density tiles (performance.staged_search, all steps run): %lld staged, %lld searched "
                  "global memory (%.1f %% staged)\n",
                  (long long)sc_tiles.staged, (long long)sc_tiles.searched,
                  100.0 * double(sc_tiles.staged) / double(sc_tiles.staged + sc_tiles.searched));
    if (sc.adaptivity.multi_rate) {
      const World::SubstepSkin sk = w->substep_skin();
      std::printf("multi-rate skin of the last second step that kept the sort (m): %.4g / %.4g, bound %.4g / %.4g "
                  "(levels 0 / 1)\n",
                  sk.measured[0], sk.measured[1], sk.bound[0], sk.bound[1]);
    }
    double n = double(p.steps);
    std::printf("levels: low %lld  high %lld  (after %d warm-up steps)\n", (long long)st.per_level[0],
                (long long)st.per_level[1], warmup);
    std::printf("phases ms/step: keys+sort %.4f  cells %.4f  reorder %.4f  density %.4f  forces %.4f  integrate %.4f"
                "  adapt %.4f%s\n",
                p.keys_sort / n, p.cells / n, p.reorder / n, p.density / n, p.forces / n, p.integrate / n, p.adapt / n,
                sc.fuse_integrate ? "  (integration inside forces where fused, performance.fuse_integrate)" : "");
    std::printf("RESULT,%s,%s,%lld,%.5f,%.4e,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n", sc.name.c_str(), dev.c_str(),
                (long long)st.count, ms, st.count / (ms * 1e-3), p.keys_sort / n, p.cells / n, p.reorder / n,
                p.density / n, p.forces / n, p.integrate / n);
    return 0;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "failure: %s\n", e.what());
    return 3;
  }
}
