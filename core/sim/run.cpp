#include "core/sim/run.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <memory>

#include "core/base/error.h"
#include "core/io/output.h"
#include "core/sim/probes.h"
#include "core/sim/world.h"

namespace sph {

namespace {

// SIGINT: finish the current frame, then stop. SA_RESETHAND: a second Ctrl-C kills.
volatile sig_atomic_t g_interrupted = 0;
extern "C" void on_sigint(int) { g_interrupted = 1; }
struct SigintGuard {
  struct sigaction old {};
  SigintGuard() {
    g_interrupted = 0;
    struct sigaction sa {};
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND;
    sigaction(SIGINT, &sa, &old);
  }
  ~SigintGuard() { sigaction(SIGINT, &old, nullptr); }
};

class Progress {
 public:
  Progress(ProgressMode m, double end) : m_end(end) {
    if (m == ProgressMode::Auto) m = isatty(fileno(stderr)) ? ProgressMode::Bar : ProgressMode::Lines;
    m_mode = m;
    m_t0 = std::chrono::steady_clock::now();
  }
  void update(double t, int64_t step, int64_t n, bool final = false) {
    if (m_mode == ProgressMode::None) return;
    double frac = m_end > 0 ? std::min(1.0, t / m_end) : 1.0;
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - m_t0).count();
    double eta = frac > 1e-9 ? wall * (1.0 - frac) / frac : 0.0;
    if (m_mode == ProgressMode::Bar) {
      const int width = 30;
      int fill = int(frac * width);
      std::string bar(fill, '#');
      bar += std::string(width - fill, '.');
      std::fprintf(stderr, "\r[%s] %5.1f%%  t=%.3f/%.3f s  step %lld  %lld particles  ETA %s   ", bar.c_str(),
                   100 * frac, t, m_end, (long long)step, (long long)n, fmt_time(eta).c_str());
      if (final) std::fprintf(stderr, "\n");
      std::fflush(stderr);
    } else {
      int decile = int(frac * 10 + 1e-9);
      if (decile > m_last_decile || (final && m_last_decile < 10)) {
        m_last_decile = decile;
        std::fprintf(stderr, "progress %3.0f%%  t=%.3f/%.3f s  step %lld  %lld particles  elapsed %s  ETA %s\n",
                     100 * frac, t, m_end, (long long)step, (long long)n, fmt_time(wall).c_str(),
                     fmt_time(eta).c_str());
      }
    }
  }
  static std::string fmt_time(double s) {
    if (s < 60) return fmt::format("{:.0f}s", s);
    if (s < 3600) return fmt::format("{:.0f}m{:02.0f}s", std::floor(s / 60), std::fmod(s, 60));
    return fmt::format("{:.0f}h{:02.0f}m", std::floor(s / 3600), std::fmod(s / 60, 60));
  }

 private:
  ProgressMode m_mode;
  double m_end;
  int m_last_decile = -1;
  std::chrono::steady_clock::time_point m_t0;
};

// Stops with a message naming the first particle whose state is not finite.
void check_finite(const FrameSnapshot& f) {
  for (size_t i = 0; i < f.count(); ++i) {
    bool bad = false;
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(f.position[3 * i + a]) || !std::isfinite(f.velocity[3 * i + a])) bad = true;
    if (!std::isfinite(f.density[i])) bad = true;
    if (bad)
      throw SimulationError(fmt::format(
          "simulation blew up at t = {:.4f} s (step {}): particle id {} (level {}) has position ({}, {}, {}), "
          "velocity ({}, {}, {}), density {}; lower time.dt, raise physics.sound_speed or "
          "physics.viscosity, or enable time.velocity_limit_alpha",
          f.time, f.step, f.id[i], int(f.level[i]), f.position[3 * i], f.position[3 * i + 1], f.position[3 * i + 2],
          f.velocity[3 * i], f.velocity[3 * i + 1], f.velocity[3 * i + 2], f.density[i]));
  }
}

}  // namespace

RunSummary run_simulation(const SceneConfig& scene, const std::string& resolved_toml, const RunOptions& opt) {
  const double end = opt.end_time >= 0 ? opt.end_time : scene.end_time;
  auto world = World::create(scene, opt.backend);
  scene.root.finish();  // unknown keys are errors; the strategies have read theirs now
  world->set_timing(opt.timing);
  std::unique_ptr<OutputWriter> out;
  const auto probe_cols = probe_columns(scene);
  if (opt.write_output) {
    out = std::make_unique<OutputWriter>(opt.out_dir, resolved_toml);
    out->write_static(world->boundary());
    out->set_probe_columns(probe_cols);
    out->set_stats_columns({"time", "step", "particles", "level0", "level1", "state_insert", "state_delete",
                            "splits", "merges", "splits_frame", "merges_frame", "wall_s", "max_density_error", "mean_density_error",
                            "avg_neighbors", "max_speed"});
  }

  RunSummary sum;
  sum.device = opt.backend == Backend::Cuda ? cuda_device_name() : "cpu";
  const int64_t total_steps = int64_t(std::llround(end / scene.dt));
  const double frame_dt = 1.0 / scene.frame_rate;
  Progress progress(opt.progress, end);
  auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  int64_t frame = 0;
  double io_wall = 0;  // wall time spent on output and statistics, not in steps
  int64_t prev_splits = 0, prev_merges = 0;
  auto emit = [&](bool force_write) {
    world->sync();
    auto te = std::chrono::steady_clock::now();
    WorldStats st = world->stats();
    sum.peak_particles = std::max(sum.peak_particles, st.count);
    if (frame == 0) sum.particles_start = st.count;
    sum.particles_end = st.count;
    sum.per_level_end[0] = st.per_level[0];
    sum.per_level_end[1] = st.per_level[1];
    sum.max_density_error = std::max(sum.max_density_error, st.max_density_error);
    sum.mean_density_error = std::max(sum.mean_density_error, st.mean_density_error);
    sum.avg_neighbors = st.avg_neighbors;
    if (out) {
      FrameSnapshot snap = world->snapshot();
      snap.frame = frame;
      check_finite(snap);
      if (scene.write_frames && (frame % scene.frame_every == 0 || force_write)) out->write_frame(snap);
      if (!probe_cols.empty()) out->append_probes(snap.time, evaluate_probes(scene, snap, world->object_forces()));
      out->append_stats({world->time(), double(world->steps()), double(st.count), double(st.per_level[0]),
                         double(st.per_level[1]), double(st.per_state[1]), double(st.per_state[2]),
                         double(st.splits), double(st.merges), double(st.splits - prev_splits),
                         double(st.merges - prev_merges), wall(), st.max_density_error,
                         st.mean_density_error, st.avg_neighbors, st.max_speed});
      prev_splits = st.splits;
      prev_merges = st.merges;
    } else if (!std::isfinite(st.max_speed)) {
      throw SimulationError(fmt::format("simulation blew up at t = {:.4f} s: non-finite velocity", world->time()));
    }
    ++frame;
    progress.update(world->time(), world->steps(), st.count);
    io_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - te).count();
  };

  SigintGuard sigint;
  emit(false);
  for (int64_t s = 0; s < total_steps; ++s) {
    world->step();
    double t = world->time();
    if (t + 1e-9 >= frame * frame_dt || s + 1 == total_steps) {
      emit(s + 1 == total_steps);
      if (g_interrupted) {
        sum.interrupted = true;
        break;
      }
    }
  }
  WorldStats st = world->stats();  // synchronises: all device work is included in the wall time
  progress.update(world->time(), world->steps(), st.count, true);
  sum.wall_s = wall();
  const double step_wall = sum.wall_s - io_wall;
  sum.steps = world->steps();
  sum.frames = frame;
  sum.sim_s = world->time();
  sum.ms_per_step = sum.steps ? 1e3 * step_wall / sum.steps : 0;
  sum.particle_steps_per_s = step_wall > 0 ? double(sum.particles_end) * sum.steps / step_wall : 0;
  return sum;
}

std::string format_summary(const RunSummary& s) {
  return fmt::format(
      "particles {} (level0 {}, level1 {}; peak {}), steps {}, frames {}, simulated {:.3f} s\n"
      "wall {:.2f} s, {:.3f} ms/step, {:.3g} particle-steps/s, device {}\n"
      "max density error {:.2f}%, mean density error {:.2f}%, avg neighbours {:.1f}",
      s.particles_end, s.per_level_end[0], s.per_level_end[1], s.peak_particles, s.steps, s.frames, s.sim_s,
      s.wall_s, s.ms_per_step, s.particle_steps_per_s, s.device, 100 * s.max_density_error,
      100 * s.mean_density_error, s.avg_neighbors);
}

}  // namespace sph
