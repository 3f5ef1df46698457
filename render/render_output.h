// Pictures of a finished (or running) simulation: every saved frame OUT_DIR/frames/NNNNNN.h5
// is rendered with the fluid renderer from the scene camera at the frame's time
// (OUT_DIR/scene.resolved.toml, keyframes included) into OUT_DIR/render/NNNNNN.png.
#pragma once
#include <functional>
#include <string>
#include <vector>

namespace render {

struct RenderOutputOptions {
  int width = 0, height = 0;  // 0: the scene camera's image size
  int every = 1;              // render every k-th saved frame
  bool color_by_level = false;
  int iterations = 40;        // curvature-flow steps
  float step = 0.5f;          // curvature-flow step (fraction of the stability limit)
  // Frame strip (like the paper's Fig. 5): the saved frames nearest these simulated times,
  // side by side in OUT_DIR/render/strip.png. Empty: no strip.
  std::vector<double> strip_times;
  // OUT_DIR/render/movie.mp4 from the PNG frames through ffmpeg (RenderError when ffmpeg
  // is not installed), at this frame rate (0: the scene's output frame rate / every).
  bool mp4 = false;
  double mp4_fps = 0.0;
};

// Returns the number of PNG files written. Throws RenderError (or sph::ConfigError for
// an unreadable scene) naming the file.
int render_output_dir(const std::string& out_dir, const RenderOutputOptions& opt,
                      const std::function<void(const std::string&)>& log = {});

}  // namespace render
