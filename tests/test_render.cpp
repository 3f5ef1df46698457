// render/: the screen-space surface detector ("screen_space") on constructed particle
// sets with a known camera (front layer of a block, a ball against a CPU ray-casting
// reference, the frustum, the depth band, a moving camera, the update interval, the
// registry and its parameter errors), inside a real scene, and the fluid renderer
// (silhouette area of one sphere against the analytic projected disc, curvature flow on
// a noisy plane, PNG output). Runs on Mesa's llvmpipe through EGL surfaceless in CI; a
// machine where no EGL context can be created fails these tests with the library's
// message (EglContext.Creates) instead of skipping them.
#include <gtest/gtest.h>
#include <unistd.h>
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#include <stb/stb_image.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "render/camera_math.h"
#include "render/egl_context.h"
#include "render/fluid_renderer.h"
#include "render/render_output.h"
#include "render/screen_space_detector.h"
#include "strategies/builtin.h"
#include "tests/run_shell.h"

using namespace sph;
namespace fs = std::filesystem;

namespace {

Params params(const std::string& toml) {
  return Params(parse_toml(toml, "test.toml"), "strategies.surface", "test.toml");
}

// A particle set with just what the detector reads: positions, support radii h and the
// output flags; h = 2 dx (h_ratio 2), so the particle radius r = h / 4 = dx / 2.
struct Particles {
  float dx = 0.01f;
  std::vector<Vec3> pos;
  std::vector<float> h;
  std::vector<int8_t> surface;
  std::vector<int> ix, iy, iz;  // lattice indices (tags)
  int live = 0;

  void add(Vec3 p, int i = 0, int j = 0, int k = 0) {
    pos.push_back(p);
    h.push_back(2.f * dx);
    ix.push_back(i);
    iy.push_back(j);
    iz.push_back(k);
  }
  // n^3 block centred at the origin
  void block(int n) {
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          add(Vec3{(i - 0.5f * (n - 1)) * dx, (j - 0.5f * (n - 1)) * dx, (k - 0.5f * (n - 1)) * dx}, i, j, k);
  }
  StrategyContext ctx(const CameraState& cam) {
    live = int(pos.size());
    surface.assign(pos.size() + 8, 9);  // garbage, and past the live range
    StrategyContext c{};
    c.P.pos = pos.data();
    c.P.h = h.data();
    c.P.surface = surface.data();
    c.live = &live;
    c.capacity = int64_t(pos.size());
    c.camera = cam;
    c.scene = nullptr;  // h_ratio 2
    return c;
  }
  int count() const {
    int s = 0;
    for (int i = 0; i < live; ++i) s += surface[i] == 1;
    return s;
  }
};

CameraState camera(Vec3d eye, Vec3d target, int w = 480, int h = 360, double fov = 40.0) {
  CameraState c;
  c.eye = eye;
  c.target = target;
  c.up = {0.0, 1.0, 0.0};
  c.fov_y_deg = fov;
  c.width = w;
  c.height = h;
  return c;
}

std::string source(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }

// GL debug output for every test of this binary (set before the first context is made):
// a GL error or undefined behaviour that the driver reports (KHR_debug) fails the binary
// (ctest runs one test per process), on Mesa here as on NVIDIA, instead of passing silently.
struct GlDebugOn {
  GlDebugOn() { setenv("SPINDRIFT_GL_DEBUG", "1", 0); }
} const gl_debug_on;

class GlDebugCheck : public ::testing::Environment {
  void TearDown() override {
    for (const std::string& m : render::gl_debug_problems()) ADD_FAILURE() << m;
  }
};
::testing::Environment* const gl_debug_check = ::testing::AddGlobalTestEnvironment(new GlDebugCheck);

}  // namespace

TEST(EglContext, Creates) {
  // Fails (does not skip) where no headless context can be made: the message names
  // what is missing.
  std::shared_ptr<render::EglContext> ctx;
  try {
    ctx = render::EglContext::shared();
  } catch (const render::RenderError& e) {
    FAIL() << e.what();
  }
  EXPECT_GE(ctx->gl_major() * 10 + ctx->gl_minor(), 43) << ctx->description();
  std::printf("EGL: %s\n", ctx->description().c_str());
}

TEST(EglMissing, DetectorAndRendererFailWithAClearMessage) {
  // A child process whose EGL (libglvnd) finds no vendor library at all.
  const std::string cmd = std::string("__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent/egl_vendor.json ") +
                          "__EGL_VENDOR_LIBRARY_DIRS=/nonexistent " + RENDER_EGL_PROBE + " 2>&1";
  const spindrift_test::Result r = spindrift_test::run_shell(cmd);
  const std::string& out = r.out;
  EXPECT_EQ(r.code, 3) << out;  // the probe exits with the number of the three that failed
  EXPECT_NE(out.find("context: render: no headless OpenGL 4.3+ context could be created through EGL"), std::string::npos) << out;
  EXPECT_NE(out.find("detector: surface detector 'screen_space'"), std::string::npos) << out;
  EXPECT_NE(out.find("renderer: fluid renderer: render: no headless OpenGL"), std::string::npos) << out;
  EXPECT_NE(out.find("apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"), std::string::npos) << out;
}

// ------------------------------------------------------------------ detector

TEST(ScreenSpace, FrontLayerOfABlockIsSurfaceAndTheRestIsNot) {
  Particles s;
  s.block(8);
  render::ScreenSpaceDetector d(params(""), Backend::Cpu);
  auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}));
  d.detect(c);
  int front = 0;
  for (int i = 0; i < s.live; ++i) {
    ASSERT_TRUE(s.surface[i] == 0 || s.surface[i] == 1) << i;
    if (s.iz[i] == 7) {
      EXPECT_EQ(s.surface[i], 1) << "front particle " << s.ix[i] << "," << s.iy[i] << " not flagged";
      ++front;
    } else {
      EXPECT_EQ(s.surface[i], 0) << "hidden particle " << s.ix[i] << "," << s.iy[i] << "," << s.iz[i] << " flagged";
    }
  }
  EXPECT_EQ(front, 64);
  EXPECT_EQ(s.count(), 64);
  for (size_t i = size_t(s.live); i < s.surface.size(); ++i) EXPECT_EQ(s.surface[i], 9) << "written past live: " << i;
  EXPECT_EQ(d.width(), 480);
  EXPECT_EQ(d.height(), 360);
  // Every front particle's ID is in the image, no hidden one is.
  auto ids = d.id_image();
  std::vector<int> seen(size_t(s.live), 0);
  for (uint32_t v : ids)
    if (v) ++seen[v - 1];
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(seen[i] > 0, s.iz[i] == 7) << i;
}

TEST(ScreenSpace, MovingTheCameraToTheOtherSideFlipsTheFace) {
  Particles s;
  s.block(8);
  render::ScreenSpaceDetector d(params(""), Backend::Cpu);
  auto c = s.ctx(camera({0.0, 0.0, -0.3}, {0.0, 0.0, 0.0}));
  d.detect(c);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.surface[i], s.iz[i] == 0 ? 1 : 0) << i;
  // from +x: the ix = 7 face
  c.camera = camera({0.3, 0.0, 0.0}, {0.0, 0.0, 0.0});
  d.detect(c);
  for (int i = 0; i < s.live; ++i) EXPECT_EQ(s.surface[i], s.ix[i] == 7 ? 1 : 0) << i;
}

TEST(ScreenSpace, DepthBandAddsTheExpectedNumberOfLayers) {
  // Layers are 2 r apart: a band of b radii adds floor(b / 2) layers behind the visible one.
  for (auto [band, layers] : std::vector<std::pair<double, int>>{{0.0, 1}, {1.5, 1}, {2.5, 2}, {4.5, 3}, {6.5, 4}}) {
    SCOPED_TRACE("band " + std::to_string(band));
    Particles s;
    s.block(8);
    render::ScreenSpaceDetector d(params("band = " + std::to_string(band) + "\n"), Backend::Cpu);
    auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}));
    d.detect(c);
    for (int i = 0; i < s.live; ++i) ASSERT_EQ(s.surface[i], s.iz[i] >= 8 - layers ? 1 : 0) << s.iz[i];
    EXPECT_EQ(s.count(), 64 * layers);
  }
  // the same in metres: 2.5 r = 0.0125 m
  Particles s;
  s.block(8);
  render::ScreenSpaceDetector d(params("band_m = 0.0125\n"), Backend::Cpu);
  auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}));
  d.detect(c);
  EXPECT_EQ(s.count(), 128);
}

TEST(ScreenSpace, ParticlesOutsideTheFrustumAreNeverSurface) {
  Particles s;
  s.block(6);
  const int inside = s.live = int(s.pos.size());
  // beside the view (the half-width of the view at z = 0 is 0.3 tan(20 deg) * 4/3 = 0.146 m),
  // above it, behind the camera, and just in front of the eye (closer than the near plane)
  const Vec3 out[] = {{0.4f, 0.f, 0.f}, {-0.5f, 0.1f, 0.f}, {0.f, 0.3f, 0.f}, {0.f, 0.f, 0.5f}, {0.f, 0.f, 0.31f},
                      {0.f, 0.f, 0.2999f}};
  for (const Vec3& p : out) s.add(p, -1, -1, -1);
  render::ScreenSpaceDetector d(params("band = 100\n"), Backend::Cpu);  // even with a huge band
  auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}));
  d.detect(c);
  for (int i = inside; i < s.live; ++i) EXPECT_EQ(s.surface[i], 0) << "outside particle " << i - inside;
  // and with the band every particle inside the frustum is flagged
  for (int i = 0; i < inside; ++i) EXPECT_EQ(s.surface[i], 1) << i;
}

TEST(ScreenSpace, BallMatchesARayCastReferenceAndNeverFlagsTheFarSide) {
  // Lattice ball of radius 7 dx seen from an oblique camera. Reference: a CPU ray caster at
  // the same resolution with the same impostor radius (1.5 r) and the same rule (a
  // particle is visible when it is the nearest hit of a pixel ray, or its centre lies in
  // the frustum within R of the nearest hit at its own pixel).
  Particles s;
  const float dx = s.dx;
  const int m = 7;
  for (int k = -m; k <= m; ++k)
    for (int j = -m; j <= m; ++j)
      for (int i = -m; i <= m; ++i)
        if (i * i + j * j + k * k <= m * m) s.add(Vec3{i * dx, j * dx, k * dx}, i, j, k);
  const Vec3d eye{0.25, 0.18, 0.2};
  const int W = 240, H = 180;
  const CameraState cam = camera(eye, {0.0, 0.0, 0.0}, W, H);
  render::ScreenSpaceDetector d(params(""), Backend::Cpu);
  auto c = s.ctx(cam);
  d.detect(c);

  const int n = s.live;
  const render::CameraFrame f = render::camera_frame(cam);
  const double R = 1.5 * 0.5 * dx;
  std::vector<std::array<double, 3>> v(s.pos.size());
  for (int i = 0; i < n; ++i) {
    double p[3] = {s.pos[i].x, s.pos[i].y, s.pos[i].z};
    v[i] = f.to_view(p);
  }
  std::vector<int> ref(size_t(n), 0);
  std::vector<double> zs(size_t(W) * H, 0.0);
  for (int py = 0; py < H; ++py)
    for (int px = 0; px < W; ++px) {
      double nx = (px + 0.5) / W * 2 - 1, ny = (py + 0.5) / H * 2 - 1;
      double dir[3] = {nx / f.focal_x, ny / f.focal_y, -1.0};
      double l = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + 1.0);
      for (double& x : dir) x /= l;
      double best = 1e30;
      int who = -1;
      for (int i = 0; i < n; ++i) {
        double b = dir[0] * v[i][0] + dir[1] * v[i][1] + dir[2] * v[i][2];
        double disc = b * b - (v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2] - R * R);
        if (disc < 0) continue;
        double t = b - std::sqrt(disc);
        if (t < best) {
          best = t;
          who = i;
        }
      }
      if (who >= 0) {
        ref[who] = 1;
        zs[size_t(py) * W + px] = -dir[2] * best;
      }
    }
  for (int i = 0; i < n; ++i) {
    double z = -v[i][2];
    double ndx = f.focal_x * v[i][0] / z, ndy = f.focal_y * v[i][1] / z;
    if (std::fabs(ndx) >= 1 || std::fabs(ndy) >= 1) continue;
    int px = std::min(W - 1, int((ndx * 0.5 + 0.5) * W)), py = std::min(H - 1, int((ndy * 0.5 + 0.5) * H));
    double zz = zs[size_t(py) * W + px];
    if (zz <= 0 || z <= zz + R) ref[i] = 1;
  }
  int agree = 0, flagged = 0, far_flagged = 0, refcount = 0;
  const double el = std::sqrt(eye[0] * eye[0] + eye[1] * eye[1] + eye[2] * eye[2]);
  for (int i = 0; i < n; ++i) {
    agree += (s.surface[i] == 1) == (ref[i] == 1);
    flagged += s.surface[i] == 1;
    refcount += ref[i];
    // the far hemisphere: centre behind the plane through the ball's centre facing the eye
    double towards = (s.pos[i].x * eye[0] + s.pos[i].y * eye[1] + s.pos[i].z * eye[2]) / el;
    if (towards < -0.5 * dx) far_flagged += s.surface[i] == 1;
  }
  const double agreement = double(agree) / n;
  std::printf("ball: %d particles, %d flagged, %d in the reference, agreement %.4f\n", n, flagged, refcount, agreement);
  EXPECT_GE(agreement, 0.95);
  EXPECT_EQ(far_flagged, 0);
  EXPECT_GT(flagged, 100);
  EXPECT_LT(flagged, n / 2);
}

TEST(ScreenSpace, UpdateIntervalKeepsTheFlagsBetweenRenders) {
  Particles s;
  s.block(8);
  render::ScreenSpaceDetector d(params("interval = 3\n"), Backend::Cpu);
  EXPECT_EQ(d.params().interval, 3);
  auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}));
  d.detect(c);  // call 0: renders
  for (int i = 0; i < s.live; ++i) ASSERT_EQ(s.surface[i], s.iz[i] == 7 ? 1 : 0);
  c.camera = camera({0.0, 0.0, -0.3}, {0.0, 0.0, 0.0});
  d.detect(c);  // calls 1, 2: flags untouched
  d.detect(c);
  for (int i = 0; i < s.live; ++i) ASSERT_EQ(s.surface[i], s.iz[i] == 7 ? 1 : 0);
  EXPECT_EQ(d.renders(), 1);
  d.detect(c);  // call 3: renders from the new side
  for (int i = 0; i < s.live; ++i) ASSERT_EQ(s.surface[i], s.iz[i] == 0 ? 1 : 0);
  EXPECT_EQ(d.renders(), 2);
  EXPECT_EQ(d.calls(), 4);
}

TEST(ScreenSpace, ResolutionParameters) {
  Particles s;
  s.block(4);
  auto c = s.ctx(camera({0.0, 0.0, 0.3}, {0.0, 0.0, 0.0}, 640, 360));
  render::ScreenSpaceDetector a(params("width = 200\nheight = 100\n"), Backend::Cpu);
  a.detect(c);
  EXPECT_EQ(a.width(), 200);
  EXPECT_EQ(a.height(), 100);
  render::ScreenSpaceDetector b(params("scale = 0.25\n"), Backend::Cpu);
  b.detect(c);
  EXPECT_EQ(b.width(), 160);
  EXPECT_EQ(b.height(), 90);
  EXPECT_EQ(s.count(), 16);
}

TEST(ScreenSpace, PassesThroughTheRegistryAndParameterErrorsNameTheKey) {
  StrategyRegistry r;
  register_builtin_strategies(r);
  render::register_render_strategies(r);
  EXPECT_NO_THROW(render::register_render_strategies(r));  // idempotent
  EXPECT_TRUE(r.has(StrategyKind::Surface, "screen_space", Backend::Cpu));
  EXPECT_TRUE(r.has(StrategyKind::Surface, "center_of_mass", Backend::Cpu));
  {
    Params root(parse_toml("[strategies.surface]\ntype = \"screen_space\"\nband = 2.5\ninterval = 2\n", "t.toml"), "", "t.toml");
    auto det = r.make_surface(root.table("strategies").table("surface"), Backend::Cpu);
    ASSERT_TRUE(det);
    EXPECT_EQ(std::string(det->id()), "screen_space");
    EXPECT_NO_THROW(root.finish());
    auto* ss = dynamic_cast<render::ScreenSpaceDetector*>(det.get());
    ASSERT_NE(ss, nullptr);
    EXPECT_EQ(ss->params().band_radii, 2.5);
    EXPECT_EQ(ss->params().interval, 2);
  }
  auto error_of = [&](const std::string& body) -> std::string {
    Params root(parse_toml("[strategies.surface]\ntype = \"screen_space\"\n" + body, "t.toml"), "", "t.toml");
    try {
      auto det = r.make_surface(root.table("strategies").table("surface"), Backend::Cpu);
      root.finish();
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  struct Case {
    std::string body, key;
  };
  for (const Case& k : std::vector<Case>{{"band = -1\n", "strategies.surface.band"},
                                         {"band = 1\nband_m = 0.01\n", "strategies.surface.band_m"},
                                         {"interval = 0\n", "strategies.surface.interval"},
                                         {"width = 100\n", "strategies.surface.height"},
                                         {"height = 100\n", "strategies.surface.width"},
                                         {"width = 10\nheight = 10\nscale = 0.5\n", "strategies.surface.scale"},
                                         {"scale = 0\n", "strategies.surface.scale"},
                                         {"radius_scale = -1\n", "strategies.surface.radius_scale"},
                                         {"transfer = \"interop\"\n", "strategies.surface.transfer"},
                                         {"transfer = \"pcie\"\n", "strategies.surface.transfer"},
                                         {"bnad = 2\n", "strategies.surface.bnad"}}) {
    std::string e = error_of(k.body);
    EXPECT_NE(e.find(k.key), std::string::npos) << k.body << " -> " << e;
    EXPECT_NE(e.find("t.toml:"), std::string::npos) << e;
  }
  EXPECT_NE(error_of("bnad = 2\n").find("did you mean 'band'"), std::string::npos) << error_of("bnad = 2\n");
}

TEST(ScreenSpace, InADamBreakSurfaceParticlesExistAndAreAMinority) {
  StrategyRegistry& reg = StrategyRegistry::global();
  register_builtin_strategies(reg);
  render::register_render_strategies(reg);
  // surface_only splits exactly the detected (level-0, default-state) surface particles,
  // so the split count of the first step is the number of surface particles.
  SceneConfig s = load_scene(source("scenes/tests/dam_break_small.toml"),
                             {"adaptivity.enabled=true", "adaptivity.capacity_factor=8",
                              "strategies.surface.type=screen_space", "strategies.surface.scale=0.5",
                              "strategies.split.type=surface_only"});
  auto w = World::create(s, Backend::Cpu);
  s.root.finish();
  const int64_t n0 = w->stats().count;
  w->step();
  WorldStats st = w->stats();
  std::printf("dam break: %lld particles, %lld surface (split) in the first step\n", (long long)n0,
              (long long)st.splits);
  EXPECT_GT(st.splits, n0 / 50);
  EXPECT_LT(st.splits, n0 / 2);
  EXPECT_EQ(st.per_level[1], 8 * st.splits);
  // A camera that looks away from the fluid: nothing is surface, nothing splits.
  SceneConfig s2 = load_scene(source("scenes/tests/dam_break_small.toml"),
                              {"adaptivity.enabled=true", "adaptivity.capacity_factor=8",
                               "strategies.surface.type=screen_space", "strategies.surface.scale=0.5",
                               "strategies.split.type=surface_only"});
  auto w2 = World::create(s2, Backend::Cpu);
  CameraState away = w2->camera();
  away.target = {away.eye[0] + (away.eye[0] - away.target[0]), away.eye[1], away.eye[2] + (away.eye[2] - away.target[2])};
  w2->set_camera(away);
  w2->step();
  EXPECT_EQ(w2->stats().splits, 0);
}

// ------------------------------------------------------------------ renderer

TEST(FluidRenderer, SingleSphereSilhouetteMatchesTheProjectedDisc) {
  render::FluidRenderer fr;
  fr.settings().smoothing_iterations = 0;
  const double r = 0.05, dist = 1.0, fov = 40.0;
  const int W = 400, H = 300;
  const float pos[3] = {0.f, 0.f, 0.f};
  const float rad[1] = {float(r)};
  fr.render(pos, rad, nullptr, 1, camera({0.0, 0.0, dist}, {0.0, 0.0, 0.0}, W, H, fov));
  auto m = fr.silhouette();
  ASSERT_EQ(m.size(), size_t(W) * H);
  long area = 0;
  for (uint8_t v : m) area += v;
  // tangent cone of half-angle asin(r/d): image radius tan(asin(r/d)) * f * H/2 pixels
  const double f = 1.0 / std::tan(0.5 * fov * M_PI / 180.0);
  const double rpx = r / std::sqrt(dist * dist - r * r) * f * H / 2.0;
  const double analytic = M_PI * rpx * rpx;
  std::printf("sphere silhouette: %ld pixels, analytic disc %.1f\n", area, analytic);
  EXPECT_NEAR(double(area), analytic, 0.02 * analytic);
  // the nearest depth is dist - r at the centre
  auto z = fr.depth();
  EXPECT_NEAR(z[size_t(H / 2) * W + W / 2], dist - r, 2e-4);
  // thickness at the centre is the diameter
  auto t = fr.thickness();
  EXPECT_NEAR(t[size_t(H / 2) * W + W / 2], 2 * r, 1e-3);
}

TEST(FluidRenderer, SpheresAwayFromTheOriginAreDrawnWhereTheyProject) {
  // The sphere at the origin above would pass with every position read as zero (what the
  // NVIDIA driver showed when a position upload was lost); two spheres off the axis must
  // each cover the pixel their centre projects to, and nothing at the image centre.
  render::FluidRenderer fr;
  fr.settings().smoothing_iterations = 0;
  const int W = 400, H = 300;
  const float pos[6] = {0.15f, 0.08f, 0.f, -0.12f, -0.05f, 0.05f};
  const float rad[2] = {0.03f, 0.03f};
  const CameraState cam = camera({0.0, 0.0, 1.0}, {0.0, 0.0, 0.0}, W, H);
  fr.render(pos, rad, nullptr, 2, cam);
  auto m = fr.silhouette();
  auto z = fr.depth();
  const render::CameraFrame f = render::camera_frame(cam);
  for (int k = 0; k < 2; ++k) {
    double p[3] = {pos[3 * k], pos[3 * k + 1], pos[3 * k + 2]};
    auto v = f.to_view(p);
    int px = int((f.focal_x * v[0] / -v[2] * 0.5 + 0.5) * W), py = int((f.focal_y * v[1] / -v[2] * 0.5 + 0.5) * H);
    EXPECT_EQ(m[size_t(py) * W + px], 1) << "sphere " << k << " not at pixel " << px << "," << py;
    EXPECT_NEAR(z[size_t(py) * W + px], -v[2] - rad[k], 2e-3) << k;
  }
  EXPECT_EQ(m[size_t(H / 2) * W + W / 2], 0) << "fluid at the image centre: positions read as zero?";
}

TEST(FluidRenderer, CurvatureFlowReducesDepthRoughnessOfANoisyPlane) {
  // A 40 x 40 sheet of particles facing the camera, with random offsets along the view
  // axis of up to +-0.4 r. Roughness: standard deviation of the depth over the pixels
  // that are fluid before and after and lie well inside the sheet.
  const float dx = 0.01f, r = 0.5f * dx;
  std::vector<float> pos, rad;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> jit(-0.4f * r, 0.4f * r);
  for (int j = 0; j < 40; ++j)
    for (int i = 0; i < 40; ++i) {
      pos.insert(pos.end(), {(i - 19.5f) * dx, (j - 19.5f) * dx, jit(rng)});
      rad.push_back(r);
    }
  const int W = 320, H = 240;
  const CameraState cam = camera({0.0, 0.0, 0.8}, {0.0, 0.0, 0.0}, W, H);
  auto roughness = [&](int iterations) {
    render::FluidRenderer fr;
    fr.settings().radius_scale = 1.5f;
    fr.settings().smoothing_iterations = iterations;
    fr.render(pos.data(), rad.data(), nullptr, rad.size(), cam);
    auto z = fr.smoothed_depth();
    double s = 0, s2 = 0;
    long n = 0;
    for (int y = H / 2 - 50; y < H / 2 + 50; ++y)
      for (int x = W / 2 - 50; x < W / 2 + 50; ++x) {
        double v = z[size_t(y) * W + x];
        EXPECT_GT(v, 0.0) << x << "," << y;
        EXPECT_TRUE(std::isfinite(v));
        s += v;
        s2 += v * v;
        ++n;
      }
    double mean = s / n;
    return std::sqrt(std::max(0.0, s2 / n - mean * mean));
  };
  const double raw = roughness(0), smooth20 = roughness(20), smooth80 = roughness(80);
  std::printf("depth roughness: raw %.3g m, 20 iterations %.3g m, 80 iterations %.3g m\n", raw, smooth20, smooth80);
  EXPECT_GT(raw, 0.2 * r);
  EXPECT_LT(smooth20, 0.7 * raw);
  EXPECT_LT(smooth80, smooth20);
  EXPECT_LT(smooth80, 0.4 * raw);
}

TEST(FluidRenderer, WritesAReadablePng) {
  Particles s;
  s.block(10);
  std::vector<float> pos, rad;
  for (size_t i = 0; i < s.pos.size(); ++i) {
    pos.insert(pos.end(), {s.pos[i].x, s.pos[i].y + 0.05f, s.pos[i].z});
    rad.push_back(0.5f * s.dx);
  }
  std::vector<int8_t> level(s.pos.size());
  for (size_t i = 0; i < level.size(); ++i) level[i] = s.iy[i] >= 5 ? 1 : 0;
  render::FluidRenderSettings st;
  st.tank_min = {-0.15, 0.0, -0.15};
  st.tank_max = {0.15, 0.3, 0.15};
  st.color_by_level = true;
  st.smoothing_iterations = 10;
  render::FluidRenderer fr(st);
  const int W = 160, H = 120;
  fr.render(pos.data(), rad.data(), level.data(), rad.size(), camera({0.25, 0.25, 0.35}, {0.0, 0.05, 0.0}, W, H));
  const fs::path dir = fs::temp_directory_path() / ("spindrift_test_render_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string file = (dir / "frame.png").string();
  fr.write_png(file);
  int w = 0, h = 0, comp = 0;
  unsigned char* img = stbi_load(file.c_str(), &w, &h, &comp, 4);
  ASSERT_NE(img, nullptr) << stbi_failure_reason();
  EXPECT_EQ(w, W);
  EXPECT_EQ(h, H);
  auto rgba = fr.rgba();
  EXPECT_EQ(0, std::memcmp(img, rgba.data(), rgba.size()));
  // fluid pixels differ from the background, and the level-1 (upper) half is tinted
  auto mask = fr.silhouette();  // rows from the bottom
  long fluid = 0;
  double red_hi = 0, red_lo = 0;
  long n_hi = 0, n_lo = 0;
  const int cy = H / 2;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!mask[size_t(y) * W + x]) continue;
      ++fluid;
      const unsigned char* p = img + 4 * (size_t(H - 1 - y) * W + x);
      (y > cy ? red_hi : red_lo) += p[0];
      (y > cy ? n_hi : n_lo) += 1;
    }
  EXPECT_GT(fluid, W * H / 20);
  ASSERT_GT(n_hi, 0);
  ASSERT_GT(n_lo, 0);
  std::printf("png: %d x %d, %ld fluid pixels, mean red upper %.1f lower %.1f\n", w, h, fluid, red_hi / n_hi, red_lo / n_lo);
  EXPECT_GT(red_hi / n_hi, red_lo / n_lo + 20);
  stbi_image_free(img);
  fs::remove_all(dir);
}

TEST(FluidRenderer, MatchesTheStoredReferenceImage) {
  // A fixed configuration (a 10^3 block with a level-1 upper half in the tank, 40
  // curvature-flow iterations) against tests/data/render_reference.png, made by this
  // renderer on Mesa llvmpipe when the shading was last changed on purpose. Set
  // SPINDRIFT_UPDATE_REFERENCE=1 to rewrite it (then look at it). Tolerance: drivers differ
  // in float rounding, so the mean absolute channel difference must stay below 2 and
  // 99% of the channels within 24 levels.
  Particles s;
  s.block(10);
  std::vector<float> pos, rad;
  std::vector<int8_t> level;
  for (size_t i = 0; i < s.pos.size(); ++i) {
    pos.insert(pos.end(), {s.pos[i].x, s.pos[i].y + 0.05f, s.pos[i].z});
    rad.push_back(0.5f * s.dx);
    level.push_back(s.iy[i] >= 5 ? 1 : 0);
  }
  render::FluidRenderSettings st;
  st.tank_min = {-0.15, 0.0, -0.15};
  st.tank_max = {0.15, 0.3, 0.15};
  st.color_by_level = true;
  st.radius_scale = 1.5f;
  render::FluidRenderer fr(st);
  const int W = 200, H = 150;
  fr.render(pos.data(), rad.data(), level.data(), rad.size(), camera({0.22, 0.2, 0.3}, {0.0, 0.05, 0.0}, W, H));
  const std::string ref = source("tests/data/render_reference.png");
  if (std::getenv("SPINDRIFT_UPDATE_REFERENCE")) {
    fs::create_directories(fs::path(ref).parent_path());
    fr.write_png(ref);
    GTEST_SKIP() << "wrote " << ref << " (SPINDRIFT_UPDATE_REFERENCE is set; compared on the next run)";
  }
  int w = 0, h = 0, comp = 0;
  unsigned char* img = stbi_load(ref.c_str(), &w, &h, &comp, 4);
  ASSERT_NE(img, nullptr) << "cannot read the reference image " << ref << " (" << stbi_failure_reason()
                          << "); make it with SPINDRIFT_UPDATE_REFERENCE=1";
  ASSERT_EQ(w, W);
  ASSERT_EQ(h, H);
  auto got = fr.rgba();
  double sum = 0;
  long far = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    int d = std::abs(int(got[i]) - int(img[i]));
    sum += d;
    far += d > 24;
  }
  stbi_image_free(img);
  const double mean = sum / double(got.size());
  std::printf("reference image: mean channel difference %.3f, %ld of %zu channels beyond 24\n", mean, far, got.size());
  EXPECT_LT(mean, 2.0);
  EXPECT_LT(double(far), 0.01 * double(got.size()));
}
