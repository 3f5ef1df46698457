// Screen-space fluid rendering after van der Laan, Green and Sainz, "Screen Space Fluid
// Rendering with Curvature Flow", I3D 2009:
//   1. sphere depth splats: each particle is a ray-cast sphere impostor; the nearest
//      view depth per pixel (and the level of that particle) is kept;
//   2. curvature flow: the depth buffer is smoothed by moving it along its screen-space
//      mean curvature for `iterations` explicit steps (their Eqs. 6-9);
//   3. thickness: additive splats of each sphere's chord length (and of level-1 spheres
//      separately, for colouring by level);
//   4. normals from the smoothed depth (the smaller one-sided difference at each pixel);
//   5. shading: Fresnel (Schlick) mix of a reflected sky and the refracted background,
//      the latter tinted by Beer-Lambert absorption exp(-k * thickness), plus a
//      Blinn-Phong specular highlight, over an analytic background of sky, floor and the
//      tank's walls (ray-traced per pixel).
// The intermediate buffers are exposed so that benchmarks can compare silhouettes and
// depths (IoU, depth error) rather than only shaded pictures.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/io/output.h"
#include "core/sim/camera.h"

namespace render {

struct FluidRenderSettings {
  int width = 0, height = 0;        // 0: the camera's image size
  int smoothing_iterations = 40;    // curvature-flow steps (0: raw sphere depth)
  float smoothing_step = 0.5f;      // fraction of the explicit stability limit of a step, in (0, 1]
  float radius_scale = 1.0f;        // sphere radius / particle radius
  bool color_by_level = false;      // tint high-resolution (level 1) fluid
  std::array<float, 3> absorption{18.f, 6.f, 2.5f};  // Beer-Lambert k per colour channel (1/m)
  std::array<float, 3> fluid_color{0.05f, 0.25f, 0.55f};
  std::array<float, 3> level1_color{0.95f, 0.35f, 0.10f};
  bool draw_tank = true;
  std::array<double, 3> tank_min{0, 0, 0}, tank_max{0, 0, 0};  // tank box (no tank if empty)
  int up_axis = 1;
};

class FluidRenderer {
 public:
  explicit FluidRenderer(const FluidRenderSettings& s = {});
  ~FluidRenderer();
  FluidRenderer(const FluidRenderer&) = delete;
  FluidRenderer& operator=(const FluidRenderer&) = delete;

  FluidRenderSettings& settings() { return m_settings; }

  // Renders n particles (positions xyz interleaved, radius in metres, level may be null)
  // from the camera. All buffers below refer to this render. Throws RenderError.
  void render(const float* pos, const float* radius, const int8_t* level, size_t n, const sph::CameraState& cam);
  // A frame of a run: radius_i = radius_scale * h_i / (2 h_ratio).
  void render(const sph::FrameSnapshot& f, double h_ratio, const sph::CameraState& cam);

  int width() const { return m_w; }
  int height() const { return m_h; }
  // Rows from the bottom of the image (GL order), width * height values each.
  std::vector<float> depth() const;           // raw sphere depth (view z in m, 0 = empty)
  std::vector<float> smoothed_depth() const;  // after curvature flow (0 = empty)
  std::vector<float> thickness() const;       // additive thickness (m)
  std::vector<uint8_t> silhouette() const;    // 1 where fluid covers the pixel
  std::vector<uint8_t> rgba() const;          // shaded image, rows from the top (PNG order)
  void write_png(const std::string& path) const;

 private:
  struct Gl;
  FluidRenderSettings m_settings;
  int m_w = 0, m_h = 0;
  std::unique_ptr<Gl> m_gl;
};

// PNG through stb_image_write, rows from the top; RenderError naming the path on failure.
void write_png_rgba(const std::string& path, int w, int h, const uint8_t* rgba);

}  // namespace render
