// Surface detector "screen_space": the paper's criterion (Section 4.3.1) that a particle
// is a surface particle when the camera sees it. Every call (or every k-th, `interval`)
//   1. uploads positions and support radii into GL buffers (CPU backend: glBufferSubData;
//      CUDA backend: CUDA-OpenGL interop, device to device, see gl_cuda_interop.h);
//   2. draws every particle as a ray-cast sphere impostor of radius
//      radius_scale * r_i, r_i = h_i / (2 h_ratio) (half the particle spacing of its level),
//      from the world's camera into an ID buffer (particle index + 1) with a depth test,
//      and writes the view depth of the front-most sphere surface of each pixel;
//   3. marks every particle whose ID lands in a pixel (a compute pass over the pixels);
//   4. also marks a particle whose centre projects into the image, lies in front of the
//      near plane and has view depth z_c <= z_s + R_i + band, z_s being the visible depth at
//      its centre's pixel and R_i its impostor radius: band = 0 keeps the visible layer
//      (and particles smaller than a pixel), and each further 2 r_i of band adds one layer
//      of a lattice of spacing 2 r_i (a compute pass over the particles);
//   5. packs the flags to bytes and copies them into P.surface (host read or interop).
// Particles outside the view frustum, behind the near plane, or behind the visible
// surface by more than the band are not surface particles. Between renders the flags
// stay in P.surface, which the core permutes with the particles.
//
// Parameters ([strategies.surface], type = "screen_space"):
//   width, height   detector image size in pixels (both or neither)
//   scale           or: fraction of the camera image size (default 1.0)
//   band            depth band behind the visible surface, in particle radii r (default 0)
//   band_m          or: in metres
//   interval        render every k-th call (default 1)
//   radius_scale    impostor radius / r (default 1.5: closes the gaps of a cubic lattice)
//   near            near plane distance in metres (default 1e-3 |eye - target|)
//   transfer        "auto" | "interop" | "host": how buffers reach GL on the CUDA backend
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/config/params.h"
#include "core/exec/backend.h"
#include "core/strategy/registry.h"
#include "core/strategy/strategy.h"

namespace render {

struct ScreenSpaceParams {
  int width = 0, height = 0;  // 0: scale * camera size
  double scale = 1.0;
  double band_radii = 0.0;
  double band_m = 0.0;
  int64_t interval = 1;
  double radius_scale = 1.5;
  double near_m = 0.0;  // 0: automatic
  std::string transfer = "auto";
};

// Reads and validates the table; ConfigError names file:line and the key.
ScreenSpaceParams read_screen_space_params(const sph::Params& p, sph::Backend b);

class ScreenSpaceDetector final : public sph::SurfaceDetector {
 public:
  static constexpr const char* kId = "screen_space";
  ScreenSpaceDetector(const sph::Params& p, sph::Backend b);
  ~ScreenSpaceDetector() override;

  const char* id() const override { return kId; }
  void detect(const sph::StrategyContext& ctx) override;

  const ScreenSpaceParams& params() const { return m_params; }
  int64_t calls() const { return m_calls; }
  int64_t renders() const { return m_renders; }
  int width() const { return m_w; }   // size of the last render
  int height() const { return m_h; }
  bool uses_interop() const { return m_interop; }
  std::string gl_description() const;
  // The last ID image (particle index + 1, 0 where empty), rows from the bottom (tests).
  std::vector<uint32_t> id_image() const;

 private:
  struct Gl;
  ScreenSpaceParams m_params;
  sph::Backend m_backend;
  bool m_interop = false;
  int64_t m_calls = 0, m_renders = 0;
  int m_w = 0, m_h = 0;
  std::unique_ptr<Gl> m_gl;
};

// Registers "screen_space" for the CPU backend and, in CUDA builds, the CUDA backend.
// Idempotent. Apps call it next to sph::register_builtin_strategies.
void register_render_strategies(sph::StrategyRegistry& r);

}  // namespace render
