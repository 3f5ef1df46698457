// Example plugin "camera_lod": a camera-distance level-of-detail split criterion for
// games. Resolution follows the player's camera instead of the flow: low-resolution
// particles near the camera split, high-resolution particles far from it merge, so that
// the detail budget is spent where the player looks.
//
//   level 0, default state:  split  if d_i < split_distance and (in view or !view_cone)
//                                    and (surface_i or !surface_only)
//   level 1, default state:  merge  if d_i > merge_distance or (view_cone and not in view)
//
// with d_i = |x_i - eye| the distance to ctx.camera.eye (World::camera(): the scene's
// [camera] keyframes, or whatever the host set through the C API). merge_distance >
// split_distance leaves a band in which a particle keeps its level: that hysteresis
// stops particles near one distance from splitting and merging on alternate decisions
// as the camera or the fluid moves (adaptivity.hysteresis_steps adds a time guard on
// top). Particles being blended in or out (insert/delete state) are left alone, as in
// the built-in criteria. P.energy receives d_i (m), so the frames show the score.
//
// "In view": inside the camera's view pyramid (vertical field of view fov, aspect
// width/height) widened by view_margin, in front of the eye. Off-screen fluid is not
// refined and merges back: in a game nobody sees it.
//
// Parameters ([strategies.split], type = "camera_lod"):
//   split_distance  float  1.0   (0, inf)   m
//   merge_distance  float  1.5 * split_distance, > split_distance   m
//   view_cone       bool   false
//   view_margin     float  0.1   [0, 1]     fraction of the half-extent of the view
//   surface_only    bool   false            split only surface particles (runs the detector)
#pragma once
#include <cmath>
#include <cstdint>

#include "plugins/sdk/spindrift_plugin.h"

namespace lod {

using sph::Vec3;

struct CameraLodPass {
  sph::ParticleView P;
  int8_t* decision;
  Vec3 eye, fwd, right, up;  // orthonormal camera frame
  float tan_y, tan_x;        // half-extent slopes of the (widened) view pyramid
  float split2, merge2;      // squared distances
  int view_cone, surface_only;

  SPH_HD bool in_view(Vec3 d) const {
    float z = sph::dot(d, fwd);
    if (!(z > 0.f)) return false;
    return fabsf(sph::dot(d, up)) <= z * tan_y && fabsf(sph::dot(d, right)) <= z * tan_x;
  }

  SPH_HD void operator()(int i) const {
    Vec3 d = P.pos[i] - eye;
    float r2 = sph::length2(d);
    P.energy[i] = sqrtf(r2);
    int8_t dec = sph::kDecideNone;
    if (P.state[i] == sph::kStateDefault) {
      bool vis = !view_cone || in_view(d);
      int8_t lv = P.level[i];
      if (lv == 0 && vis && r2 < split2 && (!surface_only || P.surface[i] != 0)) dec = sph::kDecideSplit;
      else if (lv == 1 && (!vis || r2 > merge2)) dec = sph::kDecideMerge;
    }
    decision[i] = dec;
  }
};

struct CameraLodParams {
  float split_distance, merge_distance, view_margin;
  bool view_cone, surface_only;
  explicit CameraLodParams(const sph::Params& p) {
    split_distance = float(p.get_double_in("split_distance", 1.0, 0.0, 1e9, true, false));
    merge_distance = float(p.get_double_in("merge_distance", 1.5 * split_distance, split_distance, 1e9, true, false));
    view_cone = p.get_bool("view_cone", false);
    view_margin = float(p.get_double_in("view_margin", 0.1, 0.0, 1.0));
    surface_only = p.get_bool("surface_only", false);
  }
};

// Host side: builds the pass from the camera of this step.
inline CameraLodPass make_camera_lod_pass(const sph::StrategyContext& ctx, const CameraLodParams& p) {
  const sph::CameraState& c = ctx.camera;
  auto v = [](const sph::Vec3d& a) { return Vec3{float(a[0]), float(a[1]), float(a[2])}; };
  Vec3 eye = v(c.eye), f = v(c.target) - eye;
  f = f / sph::length(f);  // eye != target (checked when the scene or the host sets it)
  Vec3 r = sph::cross(f, v(c.up));
  float rl = sph::length(r);
  r = rl > 0.f ? r / rl : Vec3{1.f, 0.f, 0.f};
  Vec3 u = sph::cross(r, f);
  const double kPi = 3.14159265358979323846;
  float ty = float(std::tan(0.5 * c.fov_y_deg * kPi / 180.0)) * (1.f + p.view_margin);
  float aspect = c.height > 0 ? float(c.width) / float(c.height) : 1.f;
  return CameraLodPass{ctx.P, ctx.decision, eye, f, r, u, ty, ty * aspect,
                       p.split_distance * p.split_distance, p.merge_distance * p.merge_distance,
                       p.view_cone ? 1 : 0, p.surface_only ? 1 : 0};
}

template <class Exec>
class CameraLod final : public sph::SplitCriterion {
 public:
  static constexpr const char* kId = "camera_lod";
  explicit CameraLod(const sph::Params& p) : m_p(p) {}
  const char* id() const override { return kId; }
  bool needs_surface() const override { return m_p.surface_only; }
  void decide(const sph::StrategyContext& ctx) override {
    Exec::for_each_dev("split_camera_lod", ctx.live, ctx.capacity, make_camera_lod_pass(ctx, m_p));
  }

 private:
  CameraLodParams m_p;
};

// One per backend (camera_lod_cpu.cpp, camera_lod_cuda.cu).
void register_cpu(sph::PluginRegistrar& r);
void register_cuda(sph::PluginRegistrar& r);

}  // namespace lod
