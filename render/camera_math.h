// View transform and perspective of a CameraState, the same on the host (tests, CPU
// reference computations) and in the shaders: view space looks down -z, with
//   ndc_x = focal_x * x / -z,  ndc_y = focal_y * y / -z,
//   focal_y = 1 / tan(fov_y / 2),  focal_x = focal_y * height / width,
// and pixel (px, py) (py from the bottom) covering ndc [-1, 1]^2 of a width x height image.
#pragma once
#include <array>
#include <cmath>

#include <Eigen/Geometry>

#include "core/sim/camera.h"
#include "render/egl_context.h"

namespace render {

struct CameraFrame {
  Eigen::Vector3d right, up, back, eye;  // orthonormal basis (back = -forward), eye in world space
  double focal_x, focal_y;

  // World -> view rotation: its rows are right, up and back.
  Eigen::Matrix3d rotation() const {
    Eigen::Matrix3d r;
    r << right.transpose(), up.transpose(), back.transpose();
    return r;
  }
  // Column-major 4x4 world -> view matrix for glUniformMatrix4fv (Eigen's default storage
  // order is column-major too).
  std::array<float, 16> view_matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    const Eigen::Matrix3d r = rotation();
    m.topLeftCorner<3, 3>() = r;
    m.topRightCorner<3, 1>() = -(r * eye);
    std::array<float, 16> out;
    Eigen::Map<Eigen::Matrix4f>(out.data()) = m.cast<float>();
    return out;
  }
  // Column-major 3x3 view -> world rotation.
  std::array<float, 9> inv_rotation() const {
    std::array<float, 9> out;
    Eigen::Map<Eigen::Matrix3f>(out.data()) = rotation().transpose().cast<float>();
    return out;
  }
  // World point to view space.
  std::array<double, 3> to_view(const double p[3]) const {
    const Eigen::Vector3d v = rotation() * (Eigen::Map<const Eigen::Vector3d>(p) - eye);
    return {v.x(), v.y(), v.z()};
  }
};

inline CameraFrame camera_frame(const sph::CameraState& c) {
  auto vec = [](const sph::Vec3d& a) { return Eigen::Vector3d(a[0], a[1], a[2]); };
  CameraFrame f;
  f.eye = vec(c.eye);
  const Eigen::Vector3d fwd = vec(c.target) - f.eye;
  if (!(fwd.squaredNorm() > 0))
    throw RenderError("render: camera eye and target coincide; move camera.target away from camera.eye");
  const Eigen::Vector3d dir = fwd.normalized();
  const Eigen::Vector3d right = dir.cross(vec(c.up));
  if (!(right.squaredNorm() > 1e-20))
    throw RenderError("render: camera.up is parallel to the viewing direction; choose another camera.up");
  f.right = right.normalized();
  f.up = f.right.cross(dir);
  f.back = -dir;
  if (!(c.fov_y_deg > 0 && c.fov_y_deg < 180))
    throw RenderError("render: camera.fov_y must lie in (0, 180) degrees");
  if (c.width <= 0 || c.height <= 0) throw RenderError("render: camera image size must be positive");
  f.focal_y = 1.0 / std::tan(0.5 * c.fov_y_deg * M_PI / 180.0);
  f.focal_x = f.focal_y * double(c.height) / double(c.width);
  return f;
}

}  // namespace render
