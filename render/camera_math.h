// View transform and perspective of a CameraState, the same on the host (tests, CPU
// reference computations) and in the shaders: view space looks down -z, with
//   ndc_x = focal_x * x / -z,  ndc_y = focal_y * y / -z,
//   focal_y = 1 / tan(fov_y / 2),  focal_x = focal_y * height / width,
// and pixel (px, py) (py from the bottom) covering ndc [-1, 1]^2 of a width x height image.
#pragma once
#include <array>
#include <cmath>

#include "core/sim/camera.h"
#include "render/egl_context.h"

namespace render {

struct CameraFrame {
  std::array<double, 3> right, up, back, eye;  // orthonormal basis (back = -forward)
  double focal_x, focal_y;

  // Column-major 4x4 world -> view matrix for glUniformMatrix4fv.
  std::array<float, 16> view_matrix() const {
    std::array<float, 16> m{};
    for (int r = 0; r < 3; ++r) {
      const auto& a = r == 0 ? right : r == 1 ? up : back;
      for (int c = 0; c < 3; ++c) m[c * 4 + r] = float(a[c]);
      m[12 + r] = float(-(a[0] * eye[0] + a[1] * eye[1] + a[2] * eye[2]));
    }
    m[15] = 1.f;
    return m;
  }
  // Column-major 3x3 view -> world rotation.
  std::array<float, 9> inv_rotation() const {
    std::array<float, 9> m{};
    for (int c = 0; c < 3; ++c) {
      const auto& a = c == 0 ? right : c == 1 ? up : back;
      for (int r = 0; r < 3; ++r) m[c * 3 + r] = float(a[r]);
    }
    return m;
  }
  // World point to view space.
  std::array<double, 3> to_view(const double p[3]) const {
    double d[3] = {p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]};
    auto dot = [&](const std::array<double, 3>& a) { return a[0] * d[0] + a[1] * d[1] + a[2] * d[2]; };
    return {dot(right), dot(up), dot(back)};
  }
};

inline CameraFrame camera_frame(const sph::CameraState& c) {
  auto sub = [](const sph::Vec3d& a, const sph::Vec3d& b) { return std::array<double, 3>{a[0] - b[0], a[1] - b[1], a[2] - b[2]}; };
  auto norm = [](std::array<double, 3> a) {
    double l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (!(l > 0)) return a;
    return std::array<double, 3>{a[0] / l, a[1] / l, a[2] / l};
  };
  auto cross = [](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::array<double, 3>{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  CameraFrame f;
  auto fwd = sub(c.target, c.eye);
  if (!(fwd[0] * fwd[0] + fwd[1] * fwd[1] + fwd[2] * fwd[2] > 0))
    throw RenderError("render: camera eye and target coincide; move camera.target away from camera.eye");
  fwd = norm(fwd);
  std::array<double, 3> up{c.up[0], c.up[1], c.up[2]};
  auto right = cross(fwd, up);
  if (!(right[0] * right[0] + right[1] * right[1] + right[2] * right[2] > 1e-20))
    throw RenderError("render: camera.up is parallel to the viewing direction; choose another camera.up");
  f.right = norm(right);
  f.up = cross(f.right, fwd);
  f.back = {-fwd[0], -fwd[1], -fwd[2]};
  f.eye = {c.eye[0], c.eye[1], c.eye[2]};
  if (!(c.fov_y_deg > 0 && c.fov_y_deg < 180))
    throw RenderError("render: camera.fov_y must lie in (0, 180) degrees");
  if (c.width <= 0 || c.height <= 0) throw RenderError("render: camera image size must be positive");
  f.focal_y = 1.0 / std::tan(0.5 * c.fov_y_deg * M_PI / 180.0);
  f.focal_x = f.focal_y * double(c.height) / double(c.width);
  return f;
}

}  // namespace render
