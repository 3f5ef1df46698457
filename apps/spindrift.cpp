// spindrift: the command-line program. Exit codes: 0 ok, 2 bad input (scene, options),
// 3 simulation or device failure, 130 interrupted.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/sim/run.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
#include "plugins/host/plugin_loader.h"
#include "render/render_output.h"
#include "render/screen_space_detector.h"

#ifndef SPINDRIFT_VERSION
#define SPINDRIFT_VERSION "0.0.0"
#endif

int main(int argc, char** argv) {
  sph::register_builtin_strategies(sph::StrategyRegistry::global());
  render::register_render_strategies(sph::StrategyRegistry::global());  // "screen_space" (render/)
  CLI::App app{"Spindrift: adaptive two-scale SPH fluids on the GPU and CPU"};
  app.set_version_flag("--version", std::string("spindrift ") + SPINDRIFT_VERSION);
  app.require_subcommand(1);
  app.footer("Exit codes: 0 success, 2 bad input (scene or options), 3 simulation or device failure, "
             "130 interrupted (Ctrl-C stops after the current frame; press it twice to kill).");

  auto* run = app.add_subcommand("run", "Run a scene and write its output");
  std::string scene_path, backend = "auto", out_dir = "out", progress = "auto";
  std::vector<std::string> sets;
  double end_time = -1;
  std::string resume_dir;
  run->add_option("scene", scene_path, "Scene file (TOML); omitted with --resume");
  run->add_option("--resume", resume_dir,
                  "Continue the run in OUT_DIR from its newest checkpoint (the scene comes from the checkpoint)");
  run->add_option("--backend", backend, "cpu | cuda | auto (CUDA when a GPU is present)")
      ->check(CLI::IsMember({"cpu", "cuda", "auto"}));
  run->add_option("--out", out_dir, "Output directory")->capture_default_str();
  run->add_option("--set", sets, "Override a scene key: key.path=value (repeatable)");
  run->add_option("--progress", progress, "auto | bar | lines | none")
      ->check(CLI::IsMember({"auto", "bar", "lines", "none"}));
  run->add_option("--end", end_time, "Simulated end time in seconds (overrides time.end)")
      ->check(CLI::PositiveNumber);
  std::vector<std::string> plugin_paths;
  run->add_option("--plugin-path", plugin_paths,
                  "Plugin file to load, or directory to search for the scene's [plugins] load names (repeatable; "
                  "SPINDRIFT_PLUGIN_PATH is read too)");
  bool render_after = false;
  run->add_flag("--render", render_after, "When the run ends, render its frames to OUT_DIR/render/NNNNNN.png");

  // spindrift render OUT_DIR: PNG pictures of the saved frames (render/render_output.h).
  auto* render_cmd = app.add_subcommand("render", "Render the saved frames of a run to OUT_DIR/render/NNNNNN.png");
  std::string render_dir;
  render::RenderOutputOptions ropt;
  render_cmd->add_option("out_dir", render_dir, "Output directory of a run (frames/, scene.resolved.toml)")->required();
  render_cmd->add_option("--width", ropt.width, "Image width in pixels (default: the scene camera's)")
      ->check(CLI::Range(1, 16384));
  render_cmd->add_option("--height", ropt.height, "Image height in pixels (default: the scene camera's)")
      ->check(CLI::Range(1, 16384));
  render_cmd->add_option("--every", ropt.every, "Render every k-th saved frame")->check(CLI::Range(1, 1000000));
  render_cmd->add_flag("--color-by-level", ropt.color_by_level, "Tint the high-resolution (level 1) fluid");
  render_cmd->add_option("--smoothing-iterations", ropt.iterations, "Curvature-flow iterations (0: none)")
      ->capture_default_str()->check(CLI::Range(0, 10000));
  render_cmd->add_option("--smoothing-step", ropt.step, "Curvature-flow step, fraction of the stability limit")
      ->capture_default_str()->check(CLI::Range(0.001, 1.0));
  render_cmd->add_option("--strip", ropt.strip_times,
                         "Also write render/strip.png: the frames nearest these times (s) side by side, e.g. "
                         "--strip 0.5,0.75,1.0")
      ->delimiter(',');
  render_cmd->add_flag("--mp4", ropt.mp4, "Also write render/movie.mp4 through ffmpeg");
  render_cmd->add_option("--fps", ropt.mp4_fps, "Frame rate of the MP4 (default: the scene's frame rate / every)")
      ->check(CLI::PositiveNumber);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  try {
    if (render_cmd->parsed()) {
      const int n = render::render_output_dir(render_dir, ropt,
                                              [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); });
      std::printf("rendered %d frames into %s/render\n", n, render_dir.c_str());
      return 0;
    }
    // --resume OUT_DIR: scene text, output directory and end time come from the checkpoint.
    if (resume_dir.empty() && scene_path.empty())
      throw sph::ConfigError("run: a scene file is required (or --resume OUT_DIR to continue a run)");
    if (!resume_dir.empty() && !scene_path.empty())
      throw sph::ConfigError("run --resume " + resume_dir + ": give no scene file ('" + scene_path +
                             "'); the scene is read from the checkpoint");
    if (!resume_dir.empty() && run->count("--out") && out_dir != resume_dir)
      throw sph::ConfigError("run --resume " + resume_dir + ": --out " + out_dir +
                             " differs; a resumed run writes into the directory it continues");
    if (!resume_dir.empty()) {
      out_dir = resume_dir;
      scene_path = resume_dir + "/scene.resolved.toml";
    }
    sph::SceneConfig scene =
        resume_dir.empty()
            ? sph::load_scene(scene_path, sets)
            : sph::load_scene_from_string(sph::checkpoint_scene_toml(sph::newest_checkpoint_or_fail(resume_dir)),
                                          scene_path, sets);
    for (const auto& p : sph::load_plugins_for_scene(scene, plugin_paths))  // before the strategies are made
      std::fprintf(stderr, "spindrift: plugin %s %s from %s\n", p.name.c_str(), p.version.c_str(), p.path.c_str());
    sph::RunOptions opt;
    opt.backend = sph::resolve_backend(backend);
    opt.out_dir = out_dir;
    opt.end_time = end_time;
    opt.resume = !resume_dir.empty();
    opt.progress = progress == "bar"     ? sph::ProgressMode::Bar
                   : progress == "lines" ? sph::ProgressMode::Lines
                   : progress == "none"  ? sph::ProgressMode::None
                                         : sph::ProgressMode::Auto;
    std::fprintf(stderr, "spindrift: scene %s, backend %s%s, output %s\n", scene_path.c_str(),
                 sph::backend_name(opt.backend),
                 opt.backend == sph::Backend::Cuda ? (" (" + sph::cuda_device_name() + ")").c_str() : "",
                 out_dir.c_str());
    sph::RunSummary s = sph::run_simulation(scene, sph::to_toml(*scene.root.node()), opt);
    std::printf("%s\n", sph::format_summary(s).c_str());
    if (render_after && !s.interrupted) {
      const int n = render::render_output_dir(out_dir, ropt,
                                              [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); });
      std::printf("rendered %d frames into %s/render\n", n, out_dir.c_str());
    }
    if (s.interrupted) {
      std::fprintf(stderr, "interrupted: stopped after frame %lld at t = %.4f s; every frame written so far in %s is "
                           "complete\n", (long long)s.frames - 1, s.sim_s, out_dir.c_str());
      return 130;
    }
    return 0;
  } catch (const sph::ConfigError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const sph::SimulationError& e) {
    std::fprintf(stderr, "simulation failure: %s\n(frames written before this point are intact in %s)\n", e.what(),
                 out_dir.c_str());
    return 3;
  } catch (const sph::DeviceError& e) {
    std::fprintf(stderr, "device failure: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 3;
  }
}
