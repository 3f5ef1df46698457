#include "bench/ablation_quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "render/camera_math.h"
#include "render/fluid_renderer.h"

#include <stb/stb_easy_font.h>

namespace ablation {

double silhouette_iou(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("silhouette_iou: images of different sizes");
  int64_t i = 0, u = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    const bool x = a[k] != 0, y = b[k] != 0;
    i += x && y;
    u += x || y;
  }
  return u == 0 ? 1.0 : double(i) / double(u);
}

DepthDiff depth_difference(const std::vector<float>& za, const std::vector<uint8_t>& sa, const std::vector<float>& zb,
                           const std::vector<uint8_t>& sb, const std::vector<float>& bg) {
  const size_t n = za.size();
  if (zb.size() != n || sa.size() != n || sb.size() != n || bg.size() != n)
    throw std::invalid_argument("depth_difference: images of different sizes");
  DepthDiff d;
  double su = 0, si = 0;
  for (size_t k = 0; k < n; ++k) {
    const bool a = sa[k] != 0 && za[k] > 0, b = sb[k] != 0 && zb[k] > 0;
    if (!a && !b) continue;
    if (a && b) {
      si += std::abs(double(za[k]) - double(zb[k]));
      ++d.intersection_pixels;
    }
    const double x = a ? za[k] : bg[k], y = b ? zb[k] : bg[k];
    if (!(x > 0 && y > 0)) continue;  // the empty side looks out of the scene
    su += std::abs(x - y);
    ++d.union_pixels;
  }
  d.union_mad = d.union_pixels ? su / double(d.union_pixels) : 0.0;
  d.intersection_mad = d.intersection_pixels ? si / double(d.intersection_pixels) : 0.0;
  return d;
}

std::vector<float> box_exit_depth(const sph::CameraState& cam_in, int width, int height,
                                  const std::array<double, 3>& lo, const std::array<double, 3>& hi) {
  sph::CameraState cam = cam_in;
  cam.width = width;
  cam.height = height;
  const render::CameraFrame f = render::camera_frame(cam);
  std::vector<float> z(size_t(width) * size_t(height), 0.f);
  for (int py = 0; py < height; ++py)
    for (int px = 0; px < width; ++px) {
      const double nx = (px + 0.5) / width * 2 - 1, ny = (py + 0.5) / height * 2 - 1;
      const double a = nx / f.focal_x, b = ny / f.focal_y;
      double dir[3], t0 = 0, t1 = 1e300;  // eye + s dir has view depth s
      for (int k = 0; k < 3; ++k) dir[k] = a * f.right[k] + b * f.up[k] - f.back[k];
      bool hit = true;
      for (int k = 0; k < 3 && hit; ++k) {
        if (std::abs(dir[k]) < 1e-300) {
          hit = f.eye[k] >= lo[k] && f.eye[k] <= hi[k];
          continue;
        }
        double s0 = (lo[k] - f.eye[k]) / dir[k], s1 = (hi[k] - f.eye[k]) / dir[k];
        if (s0 > s1) std::swap(s0, s1);
        t0 = std::max(t0, s0);
        t1 = std::min(t1, s1);
        hit = t0 <= t1;
      }
      if (hit && t1 > 0 && t1 < 1e300) z[size_t(py) * size_t(width) + size_t(px)] = float(t1);
    }
  return z;
}

double fine_share(const std::vector<float>& depth_all, const std::vector<uint8_t>& sil,
                  const std::vector<float>& depth_fine) {
  if (depth_all.size() != sil.size() || depth_fine.size() != sil.size())
    throw std::invalid_argument("fine_share: images of different sizes");
  int64_t covered = 0, fine = 0;
  for (size_t k = 0; k < sil.size(); ++k) {
    if (!sil[k] || !(depth_all[k] > 0)) continue;
    ++covered;
    if (depth_fine[k] > 0 && std::abs(depth_fine[k] - depth_all[k]) <= 1e-5f * depth_all[k]) ++fine;
  }
  return covered ? double(fine) / double(covered) : 0.0;
}

// ---------------------------------------------------------------------------------------
Canvas::Canvas(int w_, int h_, Rgb bg) : w(w_), h(h_), px(size_t(w_) * size_t(h_) * 4) {
  fill(0, 0, w, h, bg);
}

void Canvas::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= w || y >= h) return;
  uint8_t* p = &px[(size_t(y) * size_t(w) + size_t(x)) * 4];
  p[0] = c.r, p[1] = c.g, p[2] = c.b, p[3] = 255;
}

void Canvas::fill(int x0, int y0, int x1, int y1, Rgb c) {
  for (int y = std::max(0, y0); y < std::min(h, y1); ++y)
    for (int x = std::max(0, x0); x < std::min(w, x1); ++x) set(x, y, c);
}

void Canvas::line(double x0, double y0, double x1, double y1, Rgb c, int thickness) {
  const double len = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
  const int n = std::max(1, int(std::ceil(len * 2)));
  const int r0 = -(thickness - 1) / 2, r1 = thickness / 2;
  for (int i = 0; i <= n; ++i) {
    const double t = double(i) / n;
    const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
    for (int dy = r0; dy <= r1; ++dy)
      for (int dx = r0; dx <= r1; ++dx) set(x + dx, y + dy, c);
  }
}

void Canvas::text(int x, int y, const std::string& s, Rgb c, int scale) {
  static std::vector<char> buf(1 << 20);
  std::string t = s;
  for (char& ch : t)
    if (ch < 32 || ch > 126) ch = '?';  // the font covers printable ASCII only
  const int quads = stb_easy_font_print(0, 0, t.data(), nullptr, buf.data(), int(buf.size()));
  struct V {
    float x, y, z;
    unsigned char c[4];
  };
  const V* v = reinterpret_cast<const V*>(buf.data());
  for (int q = 0; q < quads; ++q) {
    const V* a = v + 4 * q;
    float xmin = a[0].x, xmax = a[0].x, ymin = a[0].y, ymax = a[0].y;
    for (int k = 1; k < 4; ++k) {
      xmin = std::min(xmin, a[k].x), xmax = std::max(xmax, a[k].x);
      ymin = std::min(ymin, a[k].y), ymax = std::max(ymax, a[k].y);
    }
    fill(x + int(xmin * scale), y + int(ymin * scale), x + int(xmax * scale), y + int(ymax * scale), c);
  }
}

int Canvas::text_width(const std::string& s, int scale) {
  std::string t = s;
  for (char& ch : t)
    if (ch < 32 || ch > 126) ch = '?';
  return stb_easy_font_width(t.data()) * scale;
}

void Canvas::blit(int x, int y, int bw, int bh, const uint8_t* rgba) {
  for (int j = 0; j < bh; ++j)
    for (int i = 0; i < bw; ++i) {
      const uint8_t* p = rgba + (size_t(j) * size_t(bw) + size_t(i)) * 4;
      set(x + i, y + j, {p[0], p[1], p[2]});
    }
}

void Canvas::write_png(const std::string& path) const { render::write_png_rgba(path, w, h, px.data()); }

Rgb palette(size_t i) {
  static const Rgb p[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},  {148, 103, 189},
                          {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207},
                          {0, 0, 0},      {174, 199, 232}, {255, 187, 120}, {152, 223, 138}, {255, 152, 150}};
  return p[i % (sizeof(p) / sizeof(p[0]))];
}

namespace {
// A "nice" tick step (1, 2 or 5 times a power of ten) giving about n ticks over [0, span].
double nice_step(double span, int n) {
  if (!(span > 0)) return 1;
  const double raw = span / n, p = std::pow(10.0, std::floor(std::log10(raw))), m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return b;
}
}  // namespace

void plot_lines(const std::vector<Series>& series, const std::string& title, const std::string& xlabel,
                const std::string& ylabel, const std::string& png_path) {
  const int W = 1100, H = 700, L = 90, R = 330, T = 50, B = 70;  // legend on the right
  Canvas c(W, H);
  double xmax = 0, ymax = 0;
  for (const auto& s : series)
    for (size_t k = 0; k < s.x.size(); ++k) xmax = std::max(xmax, s.x[k]), ymax = std::max(ymax, s.y[k]);
  if (!(xmax > 0)) xmax = 1;
  if (!(ymax > 0)) ymax = 1;
  const double xs = nice_step(xmax, 8), ys = nice_step(ymax, 8);
  xmax = std::ceil(xmax / xs - 1e-9) * xs;
  ymax = std::ceil(ymax / ys - 1e-9) * ys;
  const int pw = W - L - R, ph = H - T - B;
  auto X = [&](double x) { return L + x / xmax * pw; };
  auto Y = [&](double y) { return T + ph - y / ymax * ph; };
  const Rgb grid{225, 225, 225}, ink{0, 0, 0};
  for (double x = 0; x <= xmax + 1e-9 * xmax; x += xs) {
    c.line(X(x), T, X(x), T + ph, grid, 1);
    const std::string s = num(x);
    c.text(int(X(x)) - Canvas::text_width(s, 2) / 2, T + ph + 8, s, ink, 2);
  }
  for (double y = 0; y <= ymax + 1e-9 * ymax; y += ys) {
    c.line(L, Y(y), L + pw, Y(y), grid, 1);
    const std::string s = num(y);
    c.text(L - 8 - Canvas::text_width(s, 2), int(Y(y)) - 7, s, ink, 2);
  }
  c.line(L, T, L, T + ph, ink, 2);
  c.line(L, T + ph, L + pw, T + ph, ink, 2);
  c.text(L + pw / 2 - Canvas::text_width(xlabel, 2) / 2, H - 30, xlabel, ink, 2);
  c.text(10, T - 30, ylabel, ink, 2);
  c.text(L + pw / 2 - Canvas::text_width(title, 2) / 2, 8, title, ink, 2);
  for (size_t i = 0; i < series.size(); ++i) {
    const auto& s = series[i];
    const Rgb col = palette(i);
    for (size_t k = 1; k < s.x.size(); ++k) c.line(X(s.x[k - 1]), Y(s.y[k - 1]), X(s.x[k]), Y(s.y[k]), col, 3);
    const int ly = T + 10 + int(i) * 24;
    c.fill(L + pw + 20, ly + 4, L + pw + 50, ly + 9, col);
    c.text(L + pw + 58, ly, s.name, ink, 2);
  }
  c.write_png(png_path);
}

std::vector<uint8_t> downscale(const std::vector<uint8_t>& rgba, int w, int h, int f, int* ow, int* oh) {
  f = std::max(1, f);
  const int W = w / f, H = h / f;
  std::vector<uint8_t> out(size_t(W) * size_t(H) * 4);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int ch = 0; ch < 4; ++ch) {
        int s = 0;
        for (int j = 0; j < f; ++j)
          for (int i = 0; i < f; ++i) s += rgba[(size_t(y * f + j) * size_t(w) + size_t(x * f + i)) * 4 + ch];
        out[(size_t(y) * size_t(W) + size_t(x)) * 4 + ch] = uint8_t(s / (f * f));
      }
  *ow = W;
  *oh = H;
  return out;
}

}  // namespace ablation
