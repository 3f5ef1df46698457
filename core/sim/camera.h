// The camera the world is seen from: the scene's [camera] (with its keyframes) unless
// the host overrides it (World::set_camera, the C API). The screen-space surface
// detector and the renderer read it; it is a plain struct, safe in nvcc-compiled code.
#pragma once
#include "core/config/scene.h"

namespace sph {

struct CameraState {
  Vec3d eye{2.0, 1.5, 3.0};
  Vec3d target{0.8, 0.3, 0.3};
  Vec3d up{0.0, 1.0, 0.0};
  double fov_y_deg = 45.0;
  int width = 1280, height = 720;  // image size in pixels (aspect ratio, detector resolution)
};

// The scene camera at simulated time t: keyframes are interpolated linearly in time and
// held constant before the first and after the last key.
inline CameraState camera_at(const CameraConfig& c, double t) {
  CameraState s;
  s.eye = c.eye;
  s.target = c.target;
  s.up = c.up;
  s.fov_y_deg = c.fov_y_deg;
  s.width = c.width;
  s.height = c.height;
  const auto& k = c.keys;
  if (k.empty()) return s;
  if (t <= k.front().time) {
    s.eye = k.front().eye;
    s.target = k.front().target;
    return s;
  }
  if (t >= k.back().time) {
    s.eye = k.back().eye;
    s.target = k.back().target;
    return s;
  }
  for (size_t i = 1; i < k.size(); ++i) {
    if (t > k[i].time) continue;
    double a = (t - k[i - 1].time) / (k[i].time - k[i - 1].time);
    for (int d = 0; d < 3; ++d) {
      s.eye[d] = (1 - a) * k[i - 1].eye[d] + a * k[i].eye[d];
      s.target[d] = (1 - a) * k[i - 1].target[d] + a * k[i].target[d];
    }
    break;
  }
  return s;
}

}  // namespace sph
