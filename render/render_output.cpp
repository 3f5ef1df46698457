#include "render/render_output.h"

#include <fmt/format.h>

#include <algorithm>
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
  for (size_t k = 0; k < files.size(); k += size_t(opt.every)) {
    sph::FrameSnapshot f = sph::read_frame(files[k].string());
    sph::CameraState cam = sph::camera_at(scene.camera, f.time);
    r.render(f, scene.h_ratio, cam);
    const fs::path png = out / (files[k].stem().string() + ".png");
    r.write_png(png.string());
    ++written;
    if (log) log(fmt::format("render: {} ({} particles, t = {:.4f} s)", png.string(), f.count(), f.time));
  }
  return written;
}

}  // namespace render
