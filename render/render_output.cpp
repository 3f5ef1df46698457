#include "render/render_output.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "core/config/scene.h"
#include "core/io/output.h"
#include "core/sim/camera.h"
#include "render/egl_context.h"
#include "render/fluid_renderer.h"

namespace render {

namespace fs = std::filesystem;

int render_output_dir(const std::string& out_dir, const RenderOutputOptions& opt,
                      const std::function<void(const std::string&)>& log) {
  if (opt.every < 1) throw RenderError("render: --every must be at least 1");
  const fs::path dir(out_dir);
  const fs::path scene_file = dir / "scene.resolved.toml";
  const fs::path frames = dir / "frames";
  if (!fs::is_regular_file(scene_file))
    throw RenderError(fmt::format("render: '{}' is missing; is '{}' the output directory of a 'spindrift run'?",
                                  scene_file.string(), out_dir));
  if (!fs::is_directory(frames))
    throw RenderError(fmt::format("render: '{}' is missing: the run wrote no frames (output.write_frames = false?)",
                                  frames.string()));
  sph::SceneConfig scene = sph::load_scene(scene_file.string());
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(frames)) {
    const fs::path& p = e.path();
    if (e.is_regular_file() && p.extension() == ".h5" && p.stem().string().find_first_not_of("0123456789") == std::string::npos)
      files.push_back(p);
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw RenderError(fmt::format("render: no frame files NNNNNN.h5 in '{}'", frames.string()));
  const fs::path out = dir / "render";
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw RenderError(fmt::format("render: cannot create '{}': {}", out.string(), ec.message()));

  FluidRenderSettings s;
  s.width = opt.width;
  s.height = opt.height;
  s.color_by_level = opt.color_by_level;
  s.smoothing_iterations = opt.iterations;
  s.smoothing_step = opt.step;
  s.tank_min = scene.domain_min;
  s.tank_max = scene.domain_max;
  s.up_axis = scene.up_axis;
  FluidRenderer r(s);
  int written = 0;
  std::vector<double> times(files.size(), -1.0);
  for (size_t k = 0; k < files.size(); k += size_t(opt.every)) {
    sph::FrameSnapshot f = sph::read_frame(files[k].string());
    times[k] = f.time;
    sph::CameraState cam = sph::camera_at(scene.camera, f.time);
    r.render(f, scene.h_ratio, cam);
    const fs::path png = out / (files[k].stem().string() + ".png");
    r.write_png(png.string());
    ++written;
    if (log) log(fmt::format("render: {} ({} particles, t = {:.4f} s)", png.string(), f.count(), f.time));
  }

  if (!opt.strip_times.empty()) {
    // the saved frame nearest each requested time (all frames, not only every k-th)
    for (size_t k = 0; k < files.size(); ++k)
      if (times[k] < 0) times[k] = sph::read_frame(files[k].string()).time;
    std::vector<uint8_t> strip;
    int sw = 0, sh = 0;
    std::vector<std::vector<uint8_t>> tiles;
    for (double t : opt.strip_times) {
      size_t best = 0;
      for (size_t k = 1; k < files.size(); ++k)
        if (std::abs(times[k] - t) < std::abs(times[best] - t)) best = k;
      sph::FrameSnapshot f = sph::read_frame(files[best].string());
      r.render(f, scene.h_ratio, sph::camera_at(scene.camera, f.time));
      tiles.push_back(r.rgba());
      sw += r.width();
      sh = r.height();
      if (log) log(fmt::format("render: strip t = {:.4f} s: frame {} (t = {:.4f} s)", t, files[best].stem().string(), f.time));
    }
    const int tw = sw / int(tiles.size());
    strip.assign(size_t(sw) * size_t(sh) * 4, 0);
    for (size_t i = 0; i < tiles.size(); ++i)
      for (int y = 0; y < sh; ++y)
        std::copy_n(&tiles[i][size_t(y) * size_t(tw) * 4], size_t(tw) * 4,
                    &strip[(size_t(y) * size_t(sw) + i * size_t(tw)) * 4]);
    const fs::path png = out / "strip.png";
    write_png_rgba(png.string(), sw, sh, strip.data());
    if (log) log(fmt::format("render: {} ({} frames side by side)", png.string(), tiles.size()));
  }

  if (opt.mp4) {
    if (std::system("command -v ffmpeg >/dev/null 2>&1") != 0)
      throw RenderError("render: --mp4 needs ffmpeg, which is not installed (apt-get install ffmpeg); the PNG frames "
                        "are in " + out.string());
    const double fps = opt.mp4_fps > 0 ? opt.mp4_fps : scene.frame_rate / double(opt.every);
    const fs::path mp4 = out / "movie.mp4";
    // glob over the NNNNNN.png names only (not strip.png); paths are single-quoted
    auto quote = [](const std::string& p) {
      std::string q = "'";
      for (char c : p) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      return q + "'";
    };
    const std::string cmd = fmt::format(
        "ffmpeg -loglevel error -y -framerate {} -pattern_type glob -i {} -pix_fmt yuv420p "
        "-vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' {}",
        fps, quote((out / "[0-9][0-9][0-9][0-9][0-9][0-9].png").string()), quote(mp4.string()));
    if (std::system(cmd.c_str()) != 0) throw RenderError("render: ffmpeg failed: " + cmd);
    if (log) log(fmt::format("render: {} ({} fps)", mp4.string(), fps));
  }
  return written;
}

}  // namespace render
