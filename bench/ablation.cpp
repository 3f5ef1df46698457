// The ablation benchmark (issue 7): runs a list of configurations (bench/configs/*.txt) on
// one backend and writes, per configuration, wall time against simulated time, ms/step,
// particle-steps/s, final and peak counts per level, splits and merges, peak device
// memory, and quality against the reference (high-resolution) run at chosen times:
// silhouette IoU and smoothed-depth difference of renders from the scene camera, front
// position and obstacle force differences from the probes, and the share of the visible
// surface covered by fine particles. Outputs in --out: ablation.csv, wall_vs_sim.csv,
// wall_vs_sim.png (like the paper's Fig. 4), frames_grid.png (like Fig. 5) and
// configs/<name>/{scene.resolved.toml, stats.csv, probes.csv, frames/} per configuration,
// and the reference's reference.toml, which --reference-from reads in a later run.
// docs/benchmarks.md describes the list format, the columns and how to run it.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <utility>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "bench/ablation_quality.h"
#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/io/output.h"
#include "core/sim/camera.h"
#include "core/sim/probes.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "render/egl_context.h"
#include "render/fluid_renderer.h"
#include "render/screen_space_detector.h"
#include "strategies/builtin.h"

#ifndef SPINDRIFT_SOURCE_DIR
#define SPINDRIFT_SOURCE_DIR "."
#endif

namespace fs = std::filesystem;
using namespace sph;

namespace {

struct Config {
  std::string name, scene;
  std::vector<std::string> sets;
  int line = 0;
};

struct ConfigList {
  std::string reference;
  std::vector<Config> configs;
};

// A path as given, else relative to the source tree (so the tool runs from anywhere).
std::string resolve_path(const std::string& p) {
  if (p.empty() || fs::path(p).is_absolute() || fs::exists(p)) return p;
  const fs::path q = fs::path(SPINDRIFT_SOURCE_DIR) / p;
  return fs::exists(q) ? q.string() : p;
}

ConfigList read_config_list(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError("ablation: cannot read the configuration list '" + path + "'");
  ConfigList L;
  std::string line;
  int ln = 0;
  while (std::getline(in, line)) {
    ++ln;
    if (auto h = line.find('#'); h != std::string::npos) line.erase(h);
    std::istringstream ss(line);
    std::vector<std::string> tok;
    for (std::string t; ss >> t;) tok.push_back(t);
    if (tok.empty()) continue;
    if (tok[0] == "reference") {
      if (tok.size() != 2) throw ConfigError(fmt::format("{}:{}: 'reference NAME' takes one name", path, ln));
      L.reference = tok[1];
      continue;
    }
    if (tok.size() < 2) throw ConfigError(fmt::format("{}:{}: expected 'NAME SCENE [key=value ...]'", path, ln));
    Config c{tok[0], tok[1], {tok.begin() + 2, tok.end()}, ln};
    for (const auto& s : c.sets)
      if (s.find('=') == std::string::npos)
        throw ConfigError(fmt::format("{}:{}: override '{}' is not key=value", path, ln, s));
    for (const auto& o : L.configs)
      if (o.name == c.name) throw ConfigError(fmt::format("{}:{}: configuration '{}' listed twice", path, ln, c.name));
    L.configs.push_back(c);
  }
  if (L.configs.empty()) throw ConfigError("ablation: no configuration in '" + path + "'");
  if (L.reference.empty()) L.reference = L.configs.front().name;
  if (std::none_of(L.configs.begin(), L.configs.end(), [&](const Config& c) { return c.name == L.reference; }))
    throw ConfigError(fmt::format("{}: reference '{}' is not in the list", path, L.reference));
  return L;
}

struct Options {
  std::string backend = "auto", out = "ablation_out", list, reference_from;
  double end = 0.2;
  std::vector<double> times{0.5, 0.75, 1.0};
  std::vector<std::string> only, sets;
  double count_scale = 1.0;
  bool quality = true;
  int width = 0, height = 0, tile_width = 400, smoothing = 40;
};

// One render of a sample: what the comparisons need.
struct View {
  int w = 0, h = 0;
  std::vector<uint8_t> sil, rgba;
  std::vector<float> z, sz, fine_z, bg;
};

struct Sample {
  double t = 0, t_actual = 0;
  bool have = false;
  int64_t frame = -1;  // the output frame written at this sample (frame_rel_path)
  double front = NAN, fx = NAN, fy = NAN, fz = NAN;
  double iou = NAN, mad_union = NAN, mad_both = NAN, fine = NAN, front_diff = NAN, force_diff = NAN, force_rel = NAN;
  std::vector<uint8_t> tile;
  int tw = 0, th = 0;
};

struct Result {
  Config cfg;
  std::string status = "ok", device, dir;
  int64_t steps = 0, initial = 0, final_total = 0, final_l[2] = {0, 0}, peak_total = 0, peak_l[2] = {0, 0};
  int64_t splits = 0, merges = 0;
  size_t peak_bytes = 0;
  double sim_s = 0, dt = 0, wall_s = 0, wall_total_s = 0, ms_per_step = NAN, pss = NAN, speedup = NAN;
  double max_density_error = 0, mean_density_error = 0, h_min = 0;
  std::vector<double> curve_t, curve_wall;
  std::vector<Sample> samples;
};

std::string sanitize(const std::string& n) {
  std::string s;
  for (char c : n) s += (std::isalnum((unsigned char)c) || c == '-' || c == '_' || c == '.') ? c : '_';
  return s;
}

// A row's status when its scene is in error: "unavailable: ..." where a strategy id is not
// registered, else "invalid: ...", each with the loader's message.
std::string config_error_status(const ConfigError& e) {
  const std::string m = e.what();
  const bool unknown = m.find("unknown") != std::string::npos && m.find("strategy") != std::string::npos;
  return (unknown ? "unavailable: " : "invalid: ") + m;
}

class Bench {
 public:
  explicit Bench(const Options& o) : m_opt(o) {}

  Result run(const Config& cfg, bool is_reference) {
    Result r;
    r.cfg = cfg;
    r.dir = (fs::path(m_opt.out) / "configs" / sanitize(cfg.name)).string();
    for (double t : m_opt.times) {
      Sample s;
      s.t = t;
      r.samples.push_back(s);
    }
    try {
      run_impl(r, is_reference);
    } catch (const ConfigError& e) {
      r.status = config_error_status(e);
    } catch (const std::exception& e) {
      r.status = std::string("failed: ") + e.what();
    }
    if (r.status != "ok")
      for (auto& s : r.samples) {
        Sample blank;
        blank.t = s.t;
        s = std::move(blank);
      }
    return r;
  }

  std::optional<std::vector<View>>& reference_views() { return m_ref_views; }

  // --check: the configuration's scene is loaded with its overrides and its world built on
  // the chosen backend (every strategy constructed, every key read), without a step or an
  // output file. Returns "ok: ..." or the status a run would have reported.
  std::string check(const Config& cfg) const {
    try {
      SceneConfig sc = scene_of(cfg);
      auto world = make_world(sc, resolve_backend(m_opt.backend));
      const WorldStats st = world->stats();
      return fmt::format("ok: {} particles (low {}, high {}), dt {:g} s", st.count, st.per_level[0], st.per_level[1],
                         sc.dt);
    } catch (const ConfigError& e) {
      return config_error_status(e);
    } catch (const std::exception& e) {
      return std::string("failed: ") + e.what();
    }
  }

  // --reference-from DIR: the reference as an earlier run of the tool stored it in
  // DIR/configs/<name>/reference.toml (its timings, counts, curve and probe samples), with
  // its renders made again from the frames it wrote at the sample times. The stored run must
  // match this one in everything that changes its numbers; the first difference is an error.
  Result load_reference(const Config& cfg, const std::string& from) {
    Result r;
    r.cfg = cfg;
    r.dir = (fs::path(from) / "configs" / sanitize(cfg.name)).string();
    const std::string file = r.dir + "/reference.toml";
    const std::string again = "; to run the reference again, leave --reference-from out";
    if (!fs::exists(file))
      throw ConfigError(fmt::format("--reference-from {}: no stored reference '{}' ({} is missing: the directory "
                                    "is not an --out of this tool, or its reference failed or ran with an older "
                                    "tool){}",
                                    from, cfg.name, file, again));
    toml::table t;
    try {
      t = toml::parse_file(file);
    } catch (const toml::parse_error& e) {
      throw ConfigError(fmt::format("--reference-from {}: cannot read '{}': {}{}", from, file, e.description(), again));
    }
    const auto str = [&](const char* k) {
      auto v = t[k].value<std::string>();
      if (!v) throw ConfigError(fmt::format("--reference-from {}: '{}' has no string '{}'{}", from, file, k, again));
      return *v;
    };
    const auto dbl = [&](const toml::node_view<toml::node>& n, const char* k) {
      auto v = n.value<double>();
      if (!v) throw ConfigError(fmt::format("--reference-from {}: '{}' has no number '{}'{}", from, file, k, again));
      return *v;
    };
    const auto D = [&](const char* k) { return dbl(t[k], k); };
    const auto I = [&](const char* k) { return int64_t(std::llround(D(k))); };
    const auto vec = [&](const char* k) {
      std::vector<double> v;
      const toml::array* a = t[k].as_array();
      if (!a) throw ConfigError(fmt::format("--reference-from {}: '{}' has no array '{}'{}", from, file, k, again));
      for (const auto& e : *a) v.push_back(e.value<double>().value_or(NAN));
      return v;
    };
    const auto same = [&](const char* what, const std::string& stored, const std::string& now) {
      if (stored != now)
        throw ConfigError(fmt::format("--reference-from {}: the stored reference '{}' ran with {} '{}', this run has "
                                      "'{}'{}",
                                      from, cfg.name, what, stored, now, again));
    };
    if (t["format"].value<int64_t>().value_or(0) != kReferenceFormat)
      throw ConfigError(fmt::format("--reference-from {}: '{}' is of another format{}", from, file, again));
    const RunKey key = run_key(cfg, device_of(resolve_backend(m_opt.backend)));
    same("the scene", str("scene"), key.scene);
    same("the overrides", str("overrides"), key.overrides);
    same("--set", str("sets"), key.sets);
    same("--end", str("end"), key.end);
    same("--count-scale", str("count_scale"), key.count_scale);
    same("--times", str("times"), key.times);
    same("the device", str("device"), key.device);
    r.device = key.device;
    for (const auto& [k, m] : kRefDoubles) r.*m = D(k);
    for (const auto& [k, get] : kRefInts) get(r) = I(k);
    r.peak_bytes = size_t(I("peak_device_bytes"));
    r.curve_t = vec("curve_time");
    r.curve_wall = vec("curve_wall_s");
    const toml::array* samples = t["samples"].as_array();
    if (!samples || samples->size() != m_opt.times.size() || r.curve_t.size() != r.curve_wall.size())
      throw ConfigError(fmt::format("--reference-from {}: '{}' is incomplete{}", from, file, again));
    std::optional<SceneConfig> sc;
    for (size_t k = 0; k < samples->size(); ++k) {
      const toml::table* e = (*samples)[k].as_table();
      if (!e || std::abs((*e)["t"].value<double>().value_or(NAN) - m_opt.times[k]) > 1e-12)
        throw ConfigError(fmt::format("--reference-from {}: sample {} of '{}' is not at t = {:g} s{}", from, k + 1,
                                      file, m_opt.times[k], again));
      Sample s;
      s.t = m_opt.times[k];
      s.have = (*e)["have"].value<bool>().value_or(false);
      if (s.have) {
        const auto get = [&](const char* n) { return (*e)[n].value<double>().value_or(NAN); };
        s.t_actual = get("t_actual");
        s.front = get("front");
        s.fx = get("force_x"), s.fy = get("force_y"), s.fz = get("force_z");
        s.frame = (*e)["frame"].value<int64_t>().value_or(-1);
      }
      r.samples.push_back(s);
    }
    if (m_opt.quality)
      for (auto& s : r.samples) {
        if (!s.have) continue;
        if (!sc) sc = scene_of(cfg);
        const std::string frame = r.dir + "/" + frame_rel_path(s.frame);
        if (s.frame < 0 || !fs::exists(frame))
          throw ConfigError(fmt::format("--reference-from {}: the frame of t = {:g} s ({}) is missing{}", from, s.t,
                                        frame, again));
        render_sample(r, *sc, read_frame(frame), s, true);
      }
    return r;
  }

 private:
  // The configuration's scene with its overrides, the global --set ones and --count-scale.
  SceneConfig scene_of(const Config& cfg) const {
    const std::string scene_path = resolve_path(cfg.scene);
    std::vector<std::string> sets = cfg.sets;
    sets.insert(sets.end(), m_opt.sets.begin(), m_opt.sets.end());
    sets.push_back("output.write_frames=true");
    SceneConfig sc = load_scene(scene_path, sets);
    if (m_opt.count_scale != 1.0) {  // a smaller (or larger) version of every scene
      if (sc.target_count > 0)
        sets.push_back(fmt::format("resolution.target_count={}", std::max<int64_t>(1, std::llround(sc.target_count * m_opt.count_scale))));
      else
        sets.push_back(fmt::format("resolution.spacing={:.9g}", sc.spacing / std::cbrt(m_opt.count_scale)));
      sc = load_scene(scene_path, sets);
    }
    return sc;
  }
  // The row's world; then its unknown keys are errors (the strategies have read theirs).
  static std::unique_ptr<World> make_world(SceneConfig& sc, Backend backend) {
    auto world = World::create(sc, backend);
    sc.root.finish();
    return world;
  }
  static std::string device_of(Backend b) { return b == Backend::Cuda ? cuda_device_name() : "cpu"; }

  void run_impl(Result& r, bool is_reference) {
    const Config& cfg = r.cfg;
    SceneConfig sc = scene_of(cfg);
    const Backend backend = resolve_backend(m_opt.backend);
    r.device = device_of(backend);
    r.dt = sc.dt;
    auto world = make_world(sc, backend);

    fs::remove_all(r.dir);
    OutputWriter out(r.dir, to_toml(*sc.root.node()));
    const auto probe_cols = probe_columns(sc);
    out.set_probe_columns(probe_cols);
    out.set_stats_columns({"time", "step", "particles", "level0", "level1", "splits", "merges", "wall_s",
                           "wall_total_s", "device_bytes", "max_density_error", "mean_density_error",
                           "avg_neighbors", "max_speed"});
    int front_col = -1, force_col = -1;
    for (const auto& p : sc.probes) {
      auto it = [&](const std::string& n) {
        return int(std::find(probe_cols.begin(), probe_cols.end(), n) - probe_cols.begin());
      };
      if (p.type == ProbeType::Front && front_col < 0) front_col = it(p.name);
      if (p.type == ProbeType::Force && force_col < 0) force_col = it(p.name + "_x");
    }

    const double end = m_opt.end;
    const int64_t total_steps = std::max<int64_t>(1, std::llround(end / sc.dt));
    const double frame_dt = 1.0 / sc.frame_rate;
    using clk = std::chrono::steady_clock;
    const auto t_start = clk::now();
    auto seg = t_start;
    double step_wall = 0, particle_steps = 0;
    int64_t frame = 0, last_steps = 0, next_frame = 0;
    size_t next_sample = 0;
    auto sec = [](clk::duration d) { return std::chrono::duration<double>(d).count(); };

    // A sample time is reached at the first step at or after it; one within half a step of
    // the end time (t = end when end / dt is not an integer) is taken at the last step.
    bool last_step = false;
    auto reached = [&](double ts) {
      return world->time() + 1e-9 >= ts || (last_step && ts <= end + 0.5 * sc.dt + 1e-12);
    };
    auto emit = [&](bool sample_now) {
      world->sync();
      step_wall += sec(clk::now() - seg);
      const WorldStats st = world->stats();
      if (!std::isfinite(st.max_speed))
        throw SimulationError(fmt::format("simulation blew up at t = {:.4f} s: non-finite velocity", world->time()));
      const int64_t steps = world->steps();
      particle_steps += double(steps - last_steps) * double(st.count);
      last_steps = steps;
      if (frame == 0) r.initial = st.count;
      r.final_total = st.count;
      r.peak_total = std::max(r.peak_total, st.count);
      for (int l = 0; l < 2; ++l) {
        r.final_l[l] = st.per_level[l];
        r.peak_l[l] = std::max(r.peak_l[l], st.per_level[l]);
      }
      r.splits = st.splits;
      r.merges = st.merges;
      r.peak_bytes = std::max(r.peak_bytes, world->device_bytes());
      r.max_density_error = std::max(r.max_density_error, st.max_density_error);
      r.mean_density_error = std::max(r.mean_density_error, st.mean_density_error);
      FrameSnapshot snap = world->snapshot();
      snap.frame = frame;
      if (frame == 0 && !snap.h.empty()) r.h_min = *std::min_element(snap.h.begin(), snap.h.end());
      const auto probes = evaluate_probes(sc, snap, world->object_forces());
      if (!probe_cols.empty()) out.append_probes(snap.time, probes);
      r.curve_t.push_back(world->time());
      r.curve_wall.push_back(step_wall);
      const double wall_total = sec(clk::now() - t_start);
      out.append_stats({world->time(), double(steps), double(st.count), double(st.per_level[0]),
                        double(st.per_level[1]), double(st.splits), double(st.merges), step_wall, wall_total,
                        double(world->device_bytes()), st.max_density_error, st.mean_density_error,
                        st.avg_neighbors, st.max_speed});
      while (sample_now && next_sample < r.samples.size() && reached(r.samples[next_sample].t)) {
        Sample& s = r.samples[next_sample++];
        s.have = true;
        s.t_actual = world->time();
        s.frame = frame;
        if (front_col >= 0 && front_col < int(probes.size())) s.front = probes[size_t(front_col)];
        if (force_col >= 0 && force_col + 2 < int(probes.size()))
          s.fx = probes[size_t(force_col)], s.fy = probes[size_t(force_col) + 1], s.fz = probes[size_t(force_col) + 2];
        out.write_frame(snap);
        if (m_opt.quality) render_sample(r, sc, snap, s, is_reference);
      }
      ++frame;
      seg = clk::now();
    };

    // Simulated times at which the stats are sampled: every output frame and every sample time.
    emit(false);
    while (next_frame * frame_dt <= 1e-9) ++next_frame;
    while (next_sample < r.samples.size() && r.samples[next_sample].t <= 1e-9) emit(true);
    for (int64_t s = 0; s < total_steps; ++s) {
      world->step();
      const double t = world->time();
      last_step = s + 1 == total_steps;
      const bool at_frame = t + 1e-9 >= next_frame * frame_dt;
      const bool at_sample = next_sample < r.samples.size() && reached(r.samples[next_sample].t);
      if (at_frame || at_sample || s + 1 == total_steps) {
        emit(at_sample);
        while (next_frame * frame_dt <= t + 1e-9) ++next_frame;
      }
    }
    r.steps = world->steps();
    r.sim_s = world->time();
    r.wall_s = step_wall;
    r.wall_total_s = sec(clk::now() - t_start);
    r.ms_per_step = r.steps ? 1e3 * step_wall / double(r.steps) : NAN;
    r.pss = step_wall > 0 ? particle_steps / step_wall : NAN;
    if (is_reference) save_reference(r);
  }

  void render_sample(Result& r, const SceneConfig& sc, const FrameSnapshot& f, Sample& s, bool is_reference) {
    if (!m_renderer) {
      render::FluidRenderSettings rs;
      rs.smoothing_iterations = m_opt.smoothing;
      rs.color_by_level = true;
      m_renderer = std::make_unique<render::FluidRenderer>(rs);
    }
    render::FluidRenderer& R = *m_renderer;
    R.settings().tank_min = sc.domain_min;
    R.settings().tank_max = sc.domain_max;
    R.settings().up_axis = sc.up_axis;
    CameraState cam = camera_at(sc.camera, s.t_actual);
    if (m_opt.width > 0 && m_opt.height > 0) cam.width = m_opt.width, cam.height = m_opt.height;
    if (is_reference) m_fine_h = std::sqrt(2.0) * r.h_min;  // between the reference's h and twice it
    View v;
    R.settings().smoothing_iterations = m_opt.smoothing;
    R.render(f, sc.h_ratio, cam);
    v.w = R.width();
    v.h = R.height();
    v.sil = R.silhouette();
    v.z = R.depth();
    v.sz = R.smoothed_depth();
    v.rgba = R.rgba();
    // The fine particles alone (raw depth only): a pixel is fine where its front depth is theirs.
    std::vector<float> pos, rad;
    std::vector<int8_t> lvl;
    const double r_per_h = 1.0 / (2.0 * sc.h_ratio);
    for (size_t i = 0; i < f.count(); ++i)
      if (f.h[i] < m_fine_h) {
        pos.insert(pos.end(), {f.position[3 * i], f.position[3 * i + 1], f.position[3 * i + 2]});
        rad.push_back(float(f.h[i] * r_per_h));
        lvl.push_back(f.level.empty() ? 0 : f.level[i]);
      }
    if (pos.empty()) {
      v.fine_z.assign(v.z.size(), 0.f);
    } else {
      R.settings().smoothing_iterations = 0;
      R.render(pos.data(), rad.data(), lvl.data(), rad.size(), cam);
      v.fine_z = R.depth();
      R.settings().smoothing_iterations = m_opt.smoothing;
    }
    v.bg = ablation::box_exit_depth(cam, v.w, v.h, sc.domain_min, sc.domain_max);
    s.fine = m_fine_h > 0 ? ablation::fine_share(v.z, v.sil, v.fine_z) : NAN;  // NAN: no reference
    const int factor = std::max(1, (v.w + m_opt.tile_width - 1) / m_opt.tile_width);
    s.tile = ablation::downscale(v.rgba, v.w, v.h, factor, &s.tw, &s.th);
    const size_t k = size_t(&s - r.samples.data());
    if (is_reference) {
      if (!m_ref_views) m_ref_views.emplace(r.samples.size());
      (*m_ref_views)[k] = std::move(v);
      compare(s, (*m_ref_views)[k], (*m_ref_views)[k]);
    } else if (m_ref_views && (*m_ref_views)[k].w > 0) {
      const View& ref = (*m_ref_views)[k];
      if (ref.w != v.w || ref.h != v.h)
        throw std::runtime_error(fmt::format("render size {}x{} differs from the reference's {}x{} (camera size); "
                                             "give --width and --height", v.w, v.h, ref.w, ref.h));
      compare(s, v, ref);
    }
  }

  // What a stored reference must share with this run (load_reference), as text.
  static constexpr int64_t kReferenceFormat = 1;
  // The reference's numbers in reference.toml: their keys and the Result members that
  // hold them (save_reference writes them, load_reference reads them back; peak_bytes,
  // a size_t, is written as peak_device_bytes beside them).
  static constexpr std::pair<const char*, double Result::*> kRefDoubles[] = {
      {"dt", &Result::dt},
      {"sim_s", &Result::sim_s},
      {"wall_s", &Result::wall_s},
      {"wall_total_s", &Result::wall_total_s},
      {"ms_per_step", &Result::ms_per_step},
      {"particle_steps_per_s", &Result::pss},
      {"max_density_error", &Result::max_density_error},
      {"mean_density_error", &Result::mean_density_error},
      {"h_min", &Result::h_min}};
  using IntField = int64_t& (*)(Result&);
  static constexpr std::pair<const char*, IntField> kRefInts[] = {
      {"steps", [](Result& r) -> int64_t& { return r.steps; }},
      {"initial_particles", [](Result& r) -> int64_t& { return r.initial; }},
      {"final_particles", [](Result& r) -> int64_t& { return r.final_total; }},
      {"peak_particles", [](Result& r) -> int64_t& { return r.peak_total; }},
      {"final_level0", [](Result& r) -> int64_t& { return r.final_l[0]; }},
      {"final_level1", [](Result& r) -> int64_t& { return r.final_l[1]; }},
      {"peak_level0", [](Result& r) -> int64_t& { return r.peak_l[0]; }},
      {"peak_level1", [](Result& r) -> int64_t& { return r.peak_l[1]; }},
      {"splits", [](Result& r) -> int64_t& { return r.splits; }},
      {"merges", [](Result& r) -> int64_t& { return r.merges; }}};
  struct RunKey {
    std::string scene, overrides, sets, end, count_scale, times, device;
  };
  RunKey run_key(const Config& cfg, const std::string& device) const {
    const auto join = [](const std::vector<std::string>& v) {
      std::string j;
      for (const auto& x : v) j += (j.empty() ? "" : " ") + x;
      return j;
    };
    RunKey k;
    k.scene = cfg.scene;
    k.overrides = join(cfg.sets);
    k.sets = join(m_opt.sets);
    k.end = fmt::format("{}", m_opt.end);  // the shortest text that reads back the same
    k.count_scale = fmt::format("{}", m_opt.count_scale);
    for (double t : m_opt.times) k.times += (k.times.empty() ? "" : ",") + fmt::format("{}", t);
    k.device = device;
    return k;
  }
  // The reference's numbers, for a later --reference-from (load_reference reads them).
  void save_reference(const Result& r) const {
    const RunKey key = run_key(r.cfg, r.device);
    toml::table t{{"format", kReferenceFormat},
                  {"name", r.cfg.name},
                  {"scene", key.scene},
                  {"overrides", key.overrides},
                  {"sets", key.sets},
                  {"end", key.end},
                  {"count_scale", key.count_scale},
                  {"times", key.times},
                  {"device", key.device},
                  {"peak_device_bytes", int64_t(r.peak_bytes)}};
    Result& rw = const_cast<Result&>(r);  // the accessors of kRefInts read here
    for (const auto& [k, m] : kRefDoubles) t.insert(k, r.*m);
    for (const auto& [k, get] : kRefInts) t.insert(k, get(rw));
    toml::array ct, cw, samples;
    for (double v : r.curve_t) ct.push_back(v);
    for (double v : r.curve_wall) cw.push_back(v);
    for (const auto& s : r.samples) {
      toml::table e{{"t", s.t}, {"have", s.have}};
      if (s.have) {
        e.insert("t_actual", s.t_actual);
        e.insert("frame", s.frame);
        e.insert("front", s.front);
        e.insert("force_x", s.fx);
        e.insert("force_y", s.fy);
        e.insert("force_z", s.fz);
      }
      samples.push_back(std::move(e));
    }
    t.insert("curve_time", std::move(ct));
    t.insert("curve_wall_s", std::move(cw));
    t.insert("samples", std::move(samples));
    const std::string file = r.dir + "/reference.toml";
    std::ofstream f(file);
    f << "# bench/ablation's reference run, for --reference-from (docs/benchmarks.md)\n" << t << "\n";
    if (!f) throw std::runtime_error("ablation: cannot write " + file);
  }

  static void compare(Sample& s, const View& v, const View& ref) {
    s.iou = ablation::silhouette_iou(v.sil, ref.sil);
    const auto d = ablation::depth_difference(v.sz, v.sil, ref.sz, ref.sil, ref.bg);
    s.mad_union = d.union_mad;
    s.mad_both = d.intersection_mad;
  }

  const Options& m_opt;
  std::unique_ptr<render::FluidRenderer> m_renderer;
  std::optional<std::vector<View>> m_ref_views;
  double m_fine_h = 0;
};

std::string csv_field(const std::string& s) {
  std::string t;
  for (char c : s) t += (c == '\n' || c == '\r') ? ' ' : c;
  if (t.find_first_of(",\"") == std::string::npos) return t;
  std::string q = "\"";
  for (char c : t) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}
std::string num(double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string(); }
std::string tname(double t) { return fmt::format("{:g}", t); }

void write_csv(const std::string& path, const std::vector<Result>& rs, const Options& o) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("ablation: cannot write " + path);
  f << "name,status,scene,overrides,device,dt,steps,sim_s,wall_s,wall_total_s,ms_per_step,particle_steps_per_s,"
       "speedup_vs_reference,initial_particles,final_particles,final_level0,final_level1,peak_particles,"
       "peak_level0,peak_level1,splits,merges,peak_device_bytes,max_density_error,mean_density_error";
  for (const char* m : {"iou", "depth_mad_union_m", "depth_mad_both_m", "fine_share", "front_diff_m",
                        "force_diff_N", "force_rel"})
    for (double t : o.times) f << "," << m << "_" << tname(t);
  f << "\n";
  for (const auto& r : rs) {
    std::string ov;
    for (const auto& s : r.cfg.sets) ov += (ov.empty() ? "" : " ") + s;
    const bool ok = r.status == "ok";
    auto I = [&](int64_t v) { return ok ? std::to_string(v) : std::string(); };
    f << csv_field(r.cfg.name) << "," << csv_field(r.status) << "," << csv_field(r.cfg.scene) << "," << csv_field(ov)
      << "," << csv_field(r.device) << "," << (ok ? num(r.dt) : "") << "," << I(r.steps) << ","
      << (ok ? num(r.sim_s) : "") << "," << (ok ? num(r.wall_s) : "") << "," << (ok ? num(r.wall_total_s) : "")
      << "," << num(r.ms_per_step) << "," << num(r.pss) << "," << num(r.speedup) << "," << I(r.initial) << ","
      << I(r.final_total) << "," << I(r.final_l[0]) << "," << I(r.final_l[1]) << "," << I(r.peak_total) << ","
      << I(r.peak_l[0]) << "," << I(r.peak_l[1]) << "," << I(r.splits) << "," << I(r.merges) << ","
      << I(int64_t(r.peak_bytes)) << "," << (ok ? num(r.max_density_error) : "") << ","
      << (ok ? num(r.mean_density_error) : "");
    for (auto m : {&Sample::iou, &Sample::mad_union, &Sample::mad_both, &Sample::fine, &Sample::front_diff,
                   &Sample::force_diff, &Sample::force_rel})
      for (const auto& s : r.samples) f << "," << num(s.*m);
    f << "\n";
  }
}

void write_grid(const std::string& path, const std::vector<Result>& rs, const Options& o, const std::string& title) {
  int tw = 0, th = 0;
  std::vector<const Result*> rows;
  for (const auto& r : rs) {
    bool any = false;
    for (const auto& s : r.samples)
      if (!s.tile.empty()) any = true, tw = std::max(tw, s.tw), th = std::max(th, s.th);
    if (any) rows.push_back(&r);
  }
  if (rows.empty()) return;
  const int label_w = 300, header = 50, gap = 4, scale = 2;
  ablation::Canvas c(label_w + int(o.times.size()) * (tw + gap), header + int(rows.size()) * (th + gap), {255, 255, 255});
  c.text(8, 6, title, {0, 0, 0}, scale);
  for (size_t j = 0; j < o.times.size(); ++j)
    c.text(label_w + int(j) * (tw + gap) + tw / 2 - 30, 28, "t = " + tname(o.times[j]) + " s", {0, 0, 0}, scale);
  for (size_t i = 0; i < rows.size(); ++i) {
    const Result& r = *rows[i];
    const int y = header + int(i) * (th + gap);
    c.text(8, y + th / 2 - 16, r.cfg.name, {0, 0, 0}, scale);
    c.text(8, y + th / 2 + 4, fmt::format("low {} high {}", r.final_l[0], r.final_l[1]), {90, 90, 90}, scale);
    for (size_t j = 0; j < r.samples.size(); ++j) {
      const Sample& s = r.samples[j];
      const int x = label_w + int(j) * (tw + gap);
      if (s.tile.empty()) {
        c.fill(x, y, x + tw, y + th, {200, 200, 200});
        continue;
      }
      c.blit(x, y, s.tw, s.th, s.tile.data());
      if (std::isfinite(s.iou))
        c.text(x + 6, y + 6, fmt::format("IoU {:.3f}  fine {:.2f}", s.iou, s.fine), {255, 255, 255}, scale);
    }
  }
  c.write_png(path);
}

}  // namespace

int main(int argc, char** argv) {
  register_builtin_strategies(StrategyRegistry::global());
  render::register_render_strategies(StrategyRegistry::global());  // "screen_space"
  CLI::App app{"Spindrift ablation benchmark: timings, counts and quality against a reference run"};
  Options o;
  o.list = "bench/configs/paper.txt";
  app.add_option("--configs", o.list, "Configuration list (bench/configs/*.txt)")->capture_default_str();
  app.add_option("--backend", o.backend, "cpu | cuda | auto")->check(CLI::IsMember({"cpu", "cuda", "auto"}))
      ->capture_default_str();
  app.add_option("--end", o.end, "Simulated end time (s); 2 for the paper's experiment")->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--out", o.out, "Output directory")->capture_default_str();
  app.add_option("--only", o.only,
                 "Run only these configurations: names, comma separated or one per --only (a name that holds a "
                 "comma matches whole); the reference always runs");
  app.add_option("--times", o.times, "Quality sample times (s), comma separated")->delimiter(',')
      ->capture_default_str();
  app.add_option("--set", o.sets, "Override for every configuration: key.path=value (repeatable)");
  app.add_option("--count-scale", o.count_scale,
                 "Multiply every scene's particle count (resolution.target_count, else spacing / cbrt) by this")
      ->check(CLI::PositiveNumber);
  app.add_option("--reference-from", o.reference_from,
                 "Take the reference from an earlier --out directory of this tool (the same list entry, --end, "
                 "--times, --set, --count-scale and device) instead of running it again")
      ->check(CLI::ExistingDirectory);
  bool no_quality = false, check_only = false;
  app.add_flag("--check", check_only,
               "Only load every configuration of the list (scene, overrides, strategies, world) and say which would "
               "not run; no step, no output; exit 2 if any would not");
  app.add_flag("--no-quality", no_quality, "No renders: no IoU, depth, fine share or frame grid (probes still)");
  app.add_option("--width", o.width, "Render width for the quality measures (default: the scene camera's)")
      ->check(CLI::Range(1, 16384));
  app.add_option("--height", o.height, "Render height (default: the scene camera's)")->check(CLI::Range(1, 16384));
  app.add_option("--tile-width", o.tile_width, "Largest tile width in frames_grid.png")->check(CLI::Range(16, 4096))
      ->capture_default_str();
  app.add_option("--smoothing-iterations", o.smoothing, "Curvature-flow iterations of the renders")
      ->check(CLI::Range(0, 10000))->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  o.quality = !no_quality;
  if ((o.width > 0) != (o.height > 0)) {
    std::fprintf(stderr, "error: give both --width and --height, or neither\n");
    return 2;
  }
  std::sort(o.times.begin(), o.times.end());
  try {
    const std::string list_path = resolve_path(o.list);
    ConfigList L = read_config_list(list_path);
    // Each --only value is a configuration's name as a whole (names may hold commas, as
    // "di=20,ok"), else a comma-separated list of names.
    const auto is_name = [&](const std::string& n) {
      return std::any_of(L.configs.begin(), L.configs.end(), [&](const Config& c) { return c.name == n; });
    };
    std::vector<std::string> only;
    for (const auto& v : o.only) {
      if (is_name(v)) {
        only.push_back(v);
        continue;
      }
      size_t at = 0;
      while (at <= v.size()) {
        const size_t comma = std::min(v.find(',', at), v.size());
        const std::string n = v.substr(at, comma - at);
        if (!is_name(n))
          throw ConfigError(fmt::format("--only {}: no configuration '{}' in {} (give a name that holds a comma "
                                        "whole, in an --only of its own)",
                                        v, n, list_path));
        only.push_back(n);
        at = comma + 1;
      }
    }
    o.only = only;
    std::vector<Config> todo;
    for (const auto& c : L.configs)
      if (c.name == L.reference) todo.insert(todo.begin(), c);  // the reference first
      else if (o.only.empty() || std::find(o.only.begin(), o.only.end(), c.name) != o.only.end()) todo.push_back(c);
    if (check_only) {  // a list is checked before device time is spent on it
      Bench bench(o);
      int bad = 0;
      for (const auto& c : todo) {
        const std::string st = bench.check(c);
        if (st.rfind("ok", 0) != 0) ++bad;
        std::printf("%s:%d: %s: %s\n", list_path.c_str(), c.line, c.name.c_str(), st.c_str());
      }
      std::printf("%zu configurations, %d would not run\n", todo.size(), bad);
      return bad ? 2 : 0;
    }
    fs::create_directories(o.out);
    Bench bench(o);
    std::vector<Result> results;
    for (size_t i = 0; i < todo.size(); ++i) {
      const bool stored = i == 0 && !o.reference_from.empty();
      std::fprintf(stderr, "ablation: [%zu/%zu] %s%s\n", i + 1, todo.size(), todo[i].name.c_str(),
                   stored ? (" (reference, stored in " + o.reference_from + ")").c_str() : i == 0 ? " (reference)" : "");
      results.push_back(stored ? bench.load_reference(todo[i], o.reference_from) : bench.run(todo[i], i == 0));
      const Result& r = results.back();
      if (r.status == "ok")
        std::fprintf(stderr, "ablation:   wall %.3f s, %.4f ms/step, final %lld (low %lld, high %lld)\n", r.wall_s,
                     r.ms_per_step, (long long)r.final_total, (long long)r.final_l[0], (long long)r.final_l[1]);
      else
        std::fprintf(stderr, "ablation:   %s\n", r.status.c_str());
    }
    // Probe differences and speed against the reference.
    const Result& ref = results.front();
    const bool ref_ok = ref.status == "ok";
    for (auto& r : results) {
      if (r.status != "ok" || !ref_ok) continue;
      r.speedup = r.wall_s > 0 ? ref.wall_s / r.wall_s : NAN;
      for (size_t k = 0; k < r.samples.size(); ++k) {
        Sample& s = r.samples[k];
        const Sample& q = ref.samples[k];
        if (!s.have || !q.have) continue;
        s.front_diff = std::abs(s.front - q.front);
        const double dx = s.fx - q.fx, dy = s.fy - q.fy, dz = s.fz - q.fz;
        s.force_diff = std::sqrt(dx * dx + dy * dy + dz * dz);
        const double fr = std::sqrt(q.fx * q.fx + q.fy * q.fy + q.fz * q.fz);
        s.force_rel = fr > 0 ? s.force_diff / fr : NAN;
      }
    }
    const std::string dev = ref.device.empty() ? o.backend : ref.device;
    write_csv((fs::path(o.out) / "ablation.csv").string(), results, o);
    {
      std::ofstream f(fs::path(o.out) / "wall_vs_sim.csv");
      f << "name,time,wall_s\n";
      for (const auto& r : results)
        for (size_t k = 0; k < r.curve_t.size(); ++k)
          f << csv_field(r.cfg.name) << "," << num(r.curve_t[k]) << "," << num(r.curve_wall[k]) << "\n";
    }
    std::vector<ablation::Series> series;
    for (const auto& r : results)
      if (r.status == "ok") series.push_back({r.cfg.name, r.curve_t, r.curve_wall});
    ablation::plot_lines(series, "Wall time against simulated time (cf. Fig. 4), " + dev, "simulated time (s)",
                         "wall time (s)", (fs::path(o.out) / "wall_vs_sim.png").string());
    if (o.quality)
      write_grid((fs::path(o.out) / "frames_grid.png").string(), results, o,
                 "Frames from the scene camera (cf. Fig. 5), orange = high resolution; IoU against " + ref.cfg.name);
    std::printf("%-34s %9s %9s %8s %8s %8s %7s %7s  %s\n", "name", "wall_s", "ms/step", "speedup", "low", "high",
                "splits", "merges", "IoU at the sample times");
    for (const auto& r : results) {
      if (r.status != "ok") {
        std::printf("%-34s %s\n", r.cfg.name.c_str(), r.status.c_str());
        continue;
      }
      std::string q;
      for (const auto& s : r.samples) q += std::isfinite(s.iou) ? fmt::format(" {:.3f}", s.iou) : " -";
      std::printf("%-34s %9.3f %9.4f %8.2f %8lld %8lld %7lld %7lld %s\n", r.cfg.name.c_str(), r.wall_s,
                  r.ms_per_step, r.speedup, (long long)r.final_l[0], (long long)r.final_l[1], (long long)r.splits,
                  (long long)r.merges, q.c_str());
    }
    std::printf("wrote %s/ablation.csv, wall_vs_sim.csv, wall_vs_sim.png%s\n", o.out.c_str(),
                o.quality ? ", frames_grid.png" : "");
    if (!ref_ok) {
      std::fprintf(stderr, "ablation: the reference '%s' did not run: %s\n", ref.cfg.name.c_str(), ref.status.c_str());
      return 3;
    }
    return 0;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 3;
  }
}
