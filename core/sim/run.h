// The run loop shared by the command-line program and the benchmarks: steps a world
// to the scene's end time, writes frames, probes and stats, reports progress.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include "core/config/scene.h"
#include "core/exec/backend.h"

namespace sph {

enum class ProgressMode { Auto, Bar, Lines, None };

struct RunOptions {
  std::string out_dir = "out";
  Backend backend = Backend::Cpu;
  ProgressMode progress = ProgressMode::Auto;
  bool write_output = true;  // false: no files (benchmarks)
  bool timing = false;       // per-phase timers
  double end_time = -1;      // < 0: the scene's (on resume: the checkpointed run's)
  bool resume = false;       // continue from the newest checkpoint in out_dir (issue 9)
};

struct RunSummary {
  int64_t particles_start = 0, particles_end = 0, steps = 0, frames = 0;
  int64_t per_level_end[2] = {0, 0};
  int64_t peak_particles = 0;
  double wall_s = 0, sim_s = 0, ms_per_step = 0, particle_steps_per_s = 0;
  double max_density_error = 0, mean_density_error = 0, avg_neighbors = 0;
  double output_s = 0;      // wall time in frame output, probes and statistics (not in ms_per_step)
  double checkpoint_s = 0;  // wall time writing checkpoints (not in ms_per_step)
  std::string device;
  bool interrupted = false;  // SIGINT: stopped cleanly after the last written frame
};

// Throws ConfigError (bad scene), SimulationError (blow-up, guard trip), DeviceError.
// A guard trip writes out_dir/failure.h5 first; every frame written before stays intact.
RunSummary run_simulation(const SceneConfig& scene, const std::string& resolved_toml, const RunOptions& opt);

std::string format_summary(const RunSummary& s);

// For run --resume: the newest checkpoint in out_dir (ConfigError naming the directory
// when there is none) and the resolved scene text stored in it.
std::string newest_checkpoint_or_fail(const std::string& out_dir);
std::string checkpoint_scene_toml(const std::string& checkpoint_path);

}  // namespace sph
