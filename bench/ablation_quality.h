// Quality measures and pictures of the ablation benchmark (bench/ablation.cpp), kept apart
// so that tests/test_ablation.cpp can check them on synthetic cases with known answers.
// Images are width x height arrays, rows from the bottom (the renderer's GL order) unless
// stated otherwise.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/sim/camera.h"

namespace ablation {

// Intersection over union of two masks (1 = fluid). Both empty: 1 (identical pictures).
double silhouette_iou(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b);

struct DepthDiff {
  double union_mad = 0;         // mean |z_a - z_b| (m) over the union of the silhouettes
  double intersection_mad = 0;  // the same over the pixels both cover
  int64_t union_pixels = 0;     // pixels of the union that entered union_mad
  int64_t intersection_pixels = 0;
};
// Depth difference of two renders. Inside the union a pixel that one render leaves empty
// takes that render's background depth (what the camera sees there instead of fluid:
// bg, 0 where the ray leaves the scene, such pixels are skipped). z = 0 means empty.
DepthDiff depth_difference(const std::vector<float>& za, const std::vector<uint8_t>& sa, const std::vector<float>& zb,
                           const std::vector<uint8_t>& sb, const std::vector<float>& bg);

// View depth (m, along the viewing direction, as the renderer's depth buffers) at which
// the ray through each pixel centre leaves the box [lo, hi] (the tank's far walls and
// floor behind the fluid); 0 where the ray misses the box. Rows from the bottom.
std::vector<float> box_exit_depth(const sph::CameraState& cam, int width, int height, const std::array<double, 3>& lo,
                                  const std::array<double, 3>& hi);

// Share of the covered pixels (sil = 1) whose front-most particle is a fine one: the
// raw depth of a render of all particles equals that of a render of the fine particles
// alone (to a relative 1e-5). 0 when nothing is covered.
double fine_share(const std::vector<float>& depth_all, const std::vector<uint8_t>& sil,
                  const std::vector<float>& depth_fine);

// --- pictures (RGBA, rows from the top, PNG order) ---
struct Rgb {
  uint8_t r, g, b;
};
struct Canvas {
  int w = 0, h = 0;
  std::vector<uint8_t> px;  // 4 w h
  Canvas(int w_, int h_, Rgb bg = {255, 255, 255});
  void set(int x, int y, Rgb c);
  void fill(int x0, int y0, int x1, int y1, Rgb c);  // [x0, x1) x [y0, y1)
  void line(double x0, double y0, double x1, double y1, Rgb c, int thickness = 2);
  // stb_easy_font text at pixel scale `scale` (the font is about 7 px high at scale 1).
  void text(int x, int y, const std::string& s, Rgb c, int scale = 1);
  static int text_width(const std::string& s, int scale = 1);
  void blit(int x, int y, int w, int h, const uint8_t* rgba);  // rows from the top
  void write_png(const std::string& path) const;
};
Rgb palette(size_t i);

struct Series {
  std::string name;
  std::vector<double> x, y;
};
// Line plot like the paper's Fig. 4: wall time against simulated time, one line per series.
void plot_lines(const std::vector<Series>& s, const std::string& title, const std::string& xlabel,
                const std::string& ylabel, const std::string& png_path);

// Box-filter downscale of an RGBA image (rows from the top) by an integer factor.
std::vector<uint8_t> downscale(const std::vector<uint8_t>& rgba, int w, int h, int factor, int* out_w, int* out_h);

}  // namespace ablation
