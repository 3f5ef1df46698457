#include "core/sim/run.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <memory>

#include "core/base/error.h"
#include "core/io/background_writer.h"
#include "core/io/output.h"
#include "core/sim/checkpoint.h"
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

// The key that sets the Eq. 10 velocity limit: the blending's alpha in two-scale scenes
// (the blending scheme owns the limit there), time.velocity_limit_alpha otherwise.
std::string velocity_limit_hint(const SceneConfig& s) {
  return s.adaptivity.enabled ? "lower strategies.blending.alpha (the Eq. 10 velocity limit)"
                              : "enable time.velocity_limit_alpha (the Eq. 10 velocity limit)";
}

// Stops with a message naming the first particle whose state is not finite.
void check_finite(const FrameSnapshot& f, const SceneConfig& s) {
  for (size_t i = 0; i < f.count(); ++i) {
    bool bad = false;
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(f.position[3 * i + a]) || !std::isfinite(f.velocity[3 * i + a])) bad = true;
    if (!std::isfinite(f.density[i])) bad = true;
    if (bad)
      throw SimulationError(fmt::format(
          "simulation blew up at t = {:.4f} s (step {}): particle id {} (level {}) has position ({}, {}, {}), "
          "velocity ({}, {}, {}), density {}; lower time.dt, raise physics.sound_speed or "
          "physics.viscosity, or {}",
          f.time, f.step, f.id[i], int(f.level[i]), f.position[3 * i], f.position[3 * i + 1], f.position[3 * i + 2],
          f.velocity[3 * i], f.velocity[3 * i + 1], f.velocity[3 * i + 2], f.density[i], velocity_limit_hint(s)));
  }
}

GuardLimits guard_limits(const SceneConfig& s) {
  const GuardConfig& g = s.guards;
  GuardLimits L;
  if (!g.enabled) return L;
  if (g.finite) L.enabled_mask |= kGuardFinite;
  if (g.density_min > 0 || g.density_max > 0) L.enabled_mask |= kGuardDensity;
  if (g.speed_limit > 0) L.enabled_mask |= kGuardSpeed;
  if (g.domain) L.enabled_mask |= kGuardDomain;
  L.rho_lo = float(g.density_min * s.rho0);
  L.rho_hi = float(g.density_max * s.rho0);
  L.speed2 = float(g.speed_limit * g.speed_limit);
  for (int a = 0; a < 3; ++a) {
    L.lo[a] = float(s.domain_min[a] - g.domain_margin);
    L.hi[a] = float(s.domain_max[a] + g.domain_margin);
  }
  if (s.open_top) L.hi[s.up_axis] += float(g.open_top_height);
  return L;
}

// The quantity that tripped, its value and the bound, as words for the message.
struct GuardFinding {
  std::string guard, quantity, detail;
  double value = 0;
};
GuardFinding describe(const SceneConfig& s, const GuardLimits& L, const GuardTrip& t) {
  GuardFinding f;
  const char* ax = "xyz";
  auto bad = [](float v) { return !std::isfinite(v); };
  if (t.reasons & kGuardFinite) {
    f.guard = "finite";
    for (int a = 0; a < 3 && f.quantity.empty(); ++a)
      if (bad(t.pos[a])) { f.quantity = std::string("position.") + ax[a]; f.value = t.pos[a]; }
    for (int a = 0; a < 3 && f.quantity.empty(); ++a)
      if (bad(t.vel[a])) { f.quantity = std::string("velocity.") + ax[a]; f.value = t.vel[a]; }
    if (f.quantity.empty()) { f.quantity = "density"; f.value = t.density; }
    f.detail = "is not finite (guards.finite)";
  } else if (t.reasons & kGuardDensity) {
    f.guard = "density";
    f.quantity = "density ratio rho/rho0";
    f.value = t.density / s.rho0;
    f.detail = fmt::format("is outside [guards.density_min, guards.density_max] = [{}, {}] (density {} kg/m^3)",
                           s.guards.density_min, s.guards.density_max > 0 ? fmt::format("{}", s.guards.density_max) : "off",
                           t.density);
  } else if (t.reasons & kGuardSpeed) {
    f.guard = "speed";
    f.quantity = "speed |v|";
    f.value = std::sqrt(double(t.vel[0]) * t.vel[0] + double(t.vel[1]) * t.vel[1] + double(t.vel[2]) * t.vel[2]);
    f.detail = fmt::format("m/s exceeds guards.speed_limit = {:.6g} m/s (h_min/dt = {:.4g} m/s, physics.sound_speed "
                           "= {:.4g} m/s)",
                           s.guards.speed_limit, s.h_min() / s.dt, s.sound_speed);
  } else {
    f.guard = "domain";
    int a = 0;
    for (int k = 0; k < 3; ++k)
      if (t.pos[k] < L.lo[k] || t.pos[k] > L.hi[k]) { a = k; break; }
    f.quantity = std::string("position.") + ax[a];
    f.value = t.pos[a];
    f.detail = fmt::format("m lies outside the guard box [{:.4g}, {:.4g}] m along {} (the domain grown by "
                           "guards.domain_margin = {:.4g} m{})",
                           L.lo[a], L.hi[a], ax[a], s.guards.domain_margin,
                           s.open_top && a == s.up_axis ? ", plus guards.open_top_height above the open top" : "");
  }
  return f;
}

}  // namespace

std::string newest_checkpoint_or_fail(const std::string& out_dir) {
  auto all = list_checkpoints(out_dir);
  if (all.empty())
    throw ConfigError(fmt::format("--resume {}: no checkpoint found in {} (checkpoints are written every "
                                  "checkpoint.every_frames frames and on Ctrl-C)",
                                  out_dir, checkpoint_dir(out_dir)));
  return all.back();
}

std::string checkpoint_scene_toml(const std::string& path) {
  CheckpointMeta meta;
  read_checkpoint_meta(path, meta);
  return meta.scene_toml;
}

RunSummary run_simulation(const SceneConfig& scene, const std::string& resolved_toml, const RunOptions& opt) {
  // Installed before any setup: a Ctrl-C while the world is built (seconds for large scenes,
  // or on a loaded machine) is honoured after the first frame instead of killing the process.
  SigintGuard sigint;
  double end = opt.end_time >= 0 ? opt.end_time : scene.end_time;
  if (opt.end_time >= 0 && opt.end_time < scene.dt)
    throw ConfigError(fmt::format("--end {} is shorter than one time step (time.dt = {} s): nothing would run; give "
                                  "an end time of at least {}",
                                  opt.end_time, scene.dt, scene.dt));
  auto world = World::create(scene, opt.backend);
  scene.root.finish();  // unknown keys are errors; the strategies have read theirs now
  world->set_timing(opt.timing);
  std::unique_ptr<OutputWriter> out;
  const auto probe_cols = probe_columns(scene);
  const std::vector<std::string> stats_cols{
      "time", "step", "particles", "level0", "level1", "state_insert", "state_delete", "splits", "merges",
      "splits_frame", "merges_frame", "wall_s", "max_density_error", "mean_density_error", "avg_neighbors",
      "max_speed"};
  if (opt.write_output) {
    out = std::make_unique<OutputWriter>(opt.out_dir, resolved_toml);
    out->write_static(world->boundary());
    if (!opt.resume) {
      out->set_probe_columns(probe_cols);
      out->set_stats_columns(stats_cols);
    }
  }
  // Frame and checkpoint files are written on a thread of their own (output.background_writes)
  // while the next steps run; declared after `out`, so that it finishes every queued file
  // before the writer closes, also when the run stops on an error.
  BackgroundWriter files(scene.background_writes);

  RunSummary sum;
  sum.device = opt.backend == Backend::Cuda ? cuda_device_name() : "cpu";

  // Resume: the newest checkpoint's state, frame counter and end time; the output
  // directory is cut back to that frame (later frames and CSV rows are rewritten).
  CheckpointMeta resumed;
  bool resuming = false;
  if (opt.resume) {
    const std::string path = newest_checkpoint_or_fail(opt.out_dir);
    WorldState state;
    read_checkpoint(path, resumed, state);
    world->restore_state(state);
    resuming = true;
    if (opt.end_time < 0) end = resumed.end_time;
    std::fprintf(stderr, "resuming from %s (frame %lld, step %lld, t = %.4f s)\n", path.c_str(),
                 (long long)resumed.frame, (long long)state.steps, world->time());
  }
  const int64_t total_steps = int64_t(std::llround(end / scene.dt));
  const double frame_dt = 1.0 / scene.frame_rate;
  // The run ends at the whole step nearest `end`: the bar counts to that time, so that a
  // finished run shows 100%.
  Progress progress(opt.progress, double(total_steps) * scene.dt);
  auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  int64_t frame = 0;
  double io_wall = 0;    // wall time spent on output and statistics, not in steps
  double ckpt_wall = 0;  // wall time spent writing checkpoints, not in steps
  int64_t prev_splits = 0, prev_merges = 0;
  const unsigned probe_needs = probe_fields(scene);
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
      // A frame that is written downloads every array and checks it; otherwise only what
      // the probes read comes back (the device statistics catch a blow-up there).
      const bool write = scene.write_frames && (frame % scene.frame_every == 0 || force_write);
      if (!write && !std::isfinite(st.max_speed)) check_finite(world->snapshot(), scene);  // names the particle
      FrameSnapshot snap;
      if (write || probe_needs) snap = world->snapshot(write ? unsigned(kSnapAll) : probe_needs);
      snap.frame = frame;
      if (write) check_finite(snap, scene);
      if (!probe_cols.empty()) out->append_probes(world->time(), evaluate_probes(scene, snap, world->object_forces()));
      if (write) {
        auto frame_data = std::make_shared<const FrameSnapshot>(std::move(snap));
        files.submit([o = out.get(), frame_data] { o->write_frame(*frame_data); });
      }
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

  // Checkpoint after output frame f: the state, the frame counter and what stats.csv needs.
  int64_t last_checkpoint = -1;
  auto checkpoint = [&](int64_t f) {
    if (!out || f == last_checkpoint) return;
    world->sync();
    const auto tc = std::chrono::steady_clock::now();
    CheckpointMeta m;
    m.frame = f;
    m.end_time = end;
    m.scene_toml = resolved_toml;
    m.backend = backend_name(opt.backend);
    m.prev_splits = prev_splits;
    m.prev_merges = prev_merges;
    auto state = std::make_shared<const WorldState>(world->save_state());
    // After the frames queued before it (one queue, in order): a checkpoint on disk
    // always has its frame on disk, which --resume relies on.
    files.submit([path = checkpoint_path(opt.out_dir, f), dir = opt.out_dir, keep = scene.checkpoint.keep,
                  m = std::move(m), state] {
      write_checkpoint(path, m, *state);
      prune_checkpoints(dir, keep);
    });
    last_checkpoint = f;
    ckpt_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
  };

  // Guards: a device pass every check_every steps, read back one check later (no host
  // synchronisation per step, so kernel launches stay queued ahead of the GPU); a trip
  // writes failure.h5 and stops. The message names the particle as it was at the step
  // that tripped; failure.h5 holds its neighbourhood at the step the trip was read.
  const GuardLimits limits = guard_limits(scene);
  const bool guards_on = limits.enabled_mask != 0;
  auto guard = [&](GuardTrip t) {
    if (t.offenders == 0) return;
    if (t.reasons == 0) t.reasons = t.reasons_any;
    GuardFinding f = describe(scene, limits, t);
    std::string msg = fmt::format(
        "guard '{}' tripped at t = {:.6f} s (step {}): particle id {} (level {}) at position ({:.6g}, {:.6g}, {:.6g}) "
        "with velocity ({:.6g}, {:.6g}, {:.6g}): {} = {:.6g} {}; {} particle{} tripped a guard this step",
        f.guard, double(t.step) * scene.dt, t.step, t.id, t.level, t.pos[0], t.pos[1], t.pos[2], t.vel[0], t.vel[1],
        t.vel[2], f.quantity, f.value, f.detail, t.offenders, t.offenders == 1 ? "" : "s");
    if (out) {
      // The queued files first (HDF5 is used by one thread at a time); a file that could
      // not be written is named in the message too.
      const std::string unwritten = files.wait_quietly();
      if (!unwritten.empty()) msg += "; an output file was not written either: " + unwritten;
      FailureDump d;
      d.quantity = f.quantity;
      d.value = f.value;
      d.time = double(t.step) * scene.dt;
      d.step = t.step;
      d.trip = t;
      d.radius = 2.0 * scene.h();
      FrameSnapshot all = world->snapshot();
      all.frame = frame;
      d.neighbourhood = select_neighbourhood(all, t, d.radius);
      const std::string path = opt.out_dir + "/failure.h5";
      msg += fmt::format("; the particle and its {} neighbours within {:.4g} m are in {}", d.neighbourhood.count(),
                         d.radius, path);
      d.message = msg;
      write_failure(path, d);
    }
    msg += ". Lower time.dt or time.cfl_number, raise physics.viscosity, " + velocity_limit_hint(scene) +
           ", or relax [guards] if the motion is physical";
    throw SimulationError(msg);
  };

  if (resuming) {
    frame = resumed.frame + 1;
    prev_splits = resumed.prev_splits;
    prev_merges = resumed.prev_merges;
    if (out) out->resume(resumed.frame, size_t(resumed.frame + 1), probe_cols, stats_cols);
    WorldStats st = world->stats();
    sum.particles_start = st.count;
    sum.peak_particles = st.count;
    last_checkpoint = resumed.frame;
  } else {
    emit(false);
  }
  for (int64_t s = world->steps(); s < total_steps; ++s) {
    world->step();
    double t = world->time();
    const bool frame_step = t + 1e-9 >= frame * frame_dt || s + 1 == total_steps;
    // No frame or checkpoint of a state that trips: a frame step is checked synchronously
    // (the frame output synchronises anyway); other steps are read one check later.
    if (guards_on && frame_step) guard(world->check_guards(limits));
    else if (guards_on && world->steps() % scene.guards.check_every == 0) guard(world->check_guards_lagged(limits));
    if (frame_step) {
      emit(s + 1 == total_steps);
      const int64_t f = frame - 1;
      const int64_t every = scene.checkpoint.every_frames;
      if (g_interrupted) {
        checkpoint(f);  // resumable: run --resume continues after this frame
        sum.interrupted = true;
        break;
      }
      if (every > 0 && f > 0 && f % every == 0 && s + 1 < total_steps) checkpoint(f);
    }
  }
  {
    // The last files: their writing is part of the run's wall time (and of the output time).
    const auto tw = std::chrono::steady_clock::now();
    files.wait();  // rethrows a file that could not be written, with its path
    io_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - tw).count();
  }
  WorldStats st = world->stats();  // synchronises: all device work is included in the wall time
  progress.update(world->time(), world->steps(), st.count, true);
  sum.wall_s = wall();
  const double step_wall = sum.wall_s - io_wall - ckpt_wall;
  sum.output_s = io_wall;
  sum.checkpoint_s = ckpt_wall;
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
      "max density error {:.2f}%, mean density error {:.2f}%, avg neighbours {:.1f}\n"
      "output and statistics {:.2f} s ({:.1f} ms per frame), checkpoints {:.2f} s",
      s.particles_end, s.per_level_end[0], s.per_level_end[1], s.peak_particles, s.steps, s.frames, s.sim_s,
      s.wall_s, s.ms_per_step, s.particle_steps_per_s, s.device, 100 * s.max_density_error,
      100 * s.mean_density_error, s.avg_neighbors, s.output_s, s.frames ? 1e3 * s.output_s / double(s.frames) : 0.0,
      s.checkpoint_s);
}

}  // namespace sph
