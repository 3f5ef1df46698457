// render/ on the GPU machine (label gpu): the screen_space detector on the CUDA backend,
// CUDA-OpenGL interop against the host-staging path and against the CPU backend on the
// same particles, and its cost per call at 35k and 280k particles at 1280 x 720, with its
// share of a step against center_of_mass in a dam break.
#include <cuda_runtime.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <string>
#include <vector>

#include "core/config/params.h"
#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "render/egl_context.h"
#include "render/screen_space_detector.h"
#include "strategies/builtin.h"

using namespace sph;

namespace {

Params params(const std::string& toml) { return Params(parse_toml(toml, "gpu.toml"), "strategies.surface", "gpu.toml"); }

#define CU(x) ASSERT_EQ((x), cudaSuccess) << #x

// GL debug output on (see test_render.cpp): driver-reported GL errors fail the test.
struct GlDebugOn {
  GlDebugOn() { setenv("SPINDRIFT_GL_DEBUG", "1", 0); }
} const gl_debug_on;
class GlDebugCheck : public ::testing::Environment {
  void TearDown() override {
    for (const std::string& m : render::gl_debug_problems()) ADD_FAILURE() << m;
  }
};
::testing::Environment* const gl_debug_check = ::testing::AddGlobalTestEnvironment(new GlDebugCheck);

// n^3 lattice block (spacing dx, h = 2 dx) with a wavy top, so that the flags are not trivial.
void block(int n, float dx, std::vector<Vec3>& pos, std::vector<float>& h) {
  pos.clear();
  h.clear();
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        float top = n * (0.8f + 0.2f * std::sin(0.3f * i) * std::cos(0.2f * k));
        if (j > top) continue;
        pos.push_back(Vec3{i * dx, j * dx, k * dx});
        h.push_back(2.f * dx);
      }
}

CameraState cam_for(int n, float dx) {
  CameraState c;
  double L = n * dx;
  c.eye = {1.6 * L, 1.3 * L, 2.2 * L};
  c.target = {0.5 * L, 0.3 * L, 0.5 * L};
  c.width = 1280;
  c.height = 720;
  return c;
}

struct DeviceSet {
  Vec3* pos = nullptr;
  float* h = nullptr;
  int8_t* surface = nullptr;
  int* live = nullptr;
  int n = 0;
  DeviceSet(const std::vector<Vec3>& p, const std::vector<float>& hh) : n(int(p.size())) {
    cudaMalloc(&pos, p.size() * sizeof(Vec3));
    cudaMalloc(&h, hh.size() * 4);
    cudaMalloc(&surface, p.size());
    cudaMalloc(&live, 4);
    cudaMemcpy(pos, p.data(), p.size() * sizeof(Vec3), cudaMemcpyHostToDevice);
    cudaMemcpy(h, hh.data(), hh.size() * 4, cudaMemcpyHostToDevice);
    cudaMemcpy(live, &n, 4, cudaMemcpyHostToDevice);
    cudaMemset(surface, 9, p.size());
  }
  ~DeviceSet() {
    cudaFree(pos);
    cudaFree(h);
    cudaFree(surface);
    cudaFree(live);
  }
  StrategyContext ctx(const CameraState& c) const {
    StrategyContext x{};
    x.P.pos = pos;
    x.P.h = h;
    x.P.surface = surface;
    x.live = live;
    x.capacity = n;
    x.camera = c;
    return x;
  }
  std::vector<int8_t> flags() const {
    std::vector<int8_t> f(static_cast<size_t>(n));
    cudaMemcpy(f.data(), surface, size_t(n), cudaMemcpyDeviceToHost);
    return f;
  }
};

}  // namespace

TEST(RenderGpu, InteropHostAndCpuBackendGiveTheSameFlags) {
  int dev = 0;
  CU(cudaGetDeviceCount(&dev));
  ASSERT_GT(dev, 0) << "no CUDA device";
  std::vector<Vec3> pos;
  std::vector<float> h;
  const int n = 40;
  const float dx = 0.01f;
  block(n, dx, pos, h);
  const CameraState cam = cam_for(n, dx);
  DeviceSet d(pos, h);

  render::ScreenSpaceDetector interop(params("band = 2.5\ntransfer = \"interop\"\n"), Backend::Cuda);
  EXPECT_TRUE(interop.uses_interop());
  std::printf("GL: %s\n", interop.gl_description().c_str());
  interop.detect(d.ctx(cam));
  CU(cudaDeviceSynchronize());
  EXPECT_TRUE(interop.uses_interop());
  auto f_interop = d.flags();
  CU(cudaMemset(d.surface, 9, size_t(d.n)));
  render::ScreenSpaceDetector host(params("band = 2.5\ntransfer = \"host\"\n"), Backend::Cuda);
  EXPECT_FALSE(host.uses_interop());
  host.detect(d.ctx(cam));
  auto f_host = d.flags();

  std::vector<int8_t> f_cpu(pos.size() + 4, 9);
  int live = int(pos.size());
  StrategyContext c{};
  c.P.pos = pos.data();
  c.P.h = h.data();
  c.P.surface = f_cpu.data();
  c.live = &live;
  c.capacity = live;
  c.camera = cam;
  render::ScreenSpaceDetector cpu(params("band = 2.5\n"), Backend::Cpu);
  cpu.detect(c);

  int surf = 0;
  for (size_t i = 0; i < pos.size(); ++i) {
    ASSERT_TRUE(f_interop[i] == 0 || f_interop[i] == 1) << i;
    ASSERT_EQ(f_interop[i], f_host[i]) << i;
    ASSERT_EQ(f_interop[i], f_cpu[i]) << i;
    surf += f_interop[i];
  }
  std::printf("%zu particles, %d surface\n", pos.size(), surf);
  EXPECT_GT(surf, 0);
  EXPECT_LT(surf, int(pos.size()) / 2);
}

// Prints the cost per call (bench/RESULTS.md quotes it; nothing is timed against a bound)
// and asserts what holds at these sizes: after 35 calls every particle carries a flag of
// 0 or 1, and both transfers flag the same particles.
TEST(RenderGpu, DetectorCostPerCallAt1280x720) {
  for (int n : {33, 66}) {  // about 35k and 280k particles
    std::vector<Vec3> pos;
    std::vector<float> h;
    const float dx = 0.01f;
    block(int(n * 1.12), dx, pos, h);
    DeviceSet d(pos, h);
    const CameraState cam = cam_for(n, dx);
    std::vector<int8_t> first;
    for (const char* transfer : {"interop", "host"}) {
      CU(cudaMemset(d.surface, 9, size_t(d.n)));
      render::ScreenSpaceDetector det(params(std::string("transfer = \"") + transfer + "\"\n"), Backend::Cuda);
      for (int k = 0; k < 5; ++k) det.detect(d.ctx(cam));
      std::vector<double> ms;
      for (int k = 0; k < 30; ++k) {
        cudaDeviceSynchronize();
        auto t0 = std::chrono::steady_clock::now();
        det.detect(d.ctx(cam));
        cudaDeviceSynchronize();
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      std::sort(ms.begin(), ms.end());
      std::printf("screen_space %s: %zu particles, %dx%d, median %.3f ms per call (min %.3f)\n", transfer, pos.size(),
                  det.width(), det.height(), ms[ms.size() / 2], ms[0]);
      const std::vector<int8_t> f = d.flags();
      size_t bad = 0, surf = 0;
      for (int8_t x : f) bad += x != 0 && x != 1, surf += x == 1;
      EXPECT_EQ(bad, 0u) << transfer << ": particles without a flag";
      EXPECT_GT(surf, 0u) << transfer;
      if (first.empty()) first = f;
      else EXPECT_TRUE(f == first) << "the host transfer flags other particles than interop at " << pos.size();
    }
  }
}

TEST(RenderGpu, ShareOfAStepAgainstCenterOfMass) {
  register_builtin_strategies(StrategyRegistry::global());
  render::register_render_strategies(StrategyRegistry::global());
  for (const char* spacing : {"0.00485", "0.00243"}) {  // about 35k and 280k particles
    for (const char* det : {"center_of_mass", "screen_space"}) {
      SceneConfig s = load_scene(std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml",
                                 {std::string("resolution.spacing=") + spacing, "adaptivity.enabled=true",
                                  "adaptivity.capacity_factor=4", std::string("strategies.surface.type=") + det,
                                  "strategies.split.type=surface_only", "adaptivity.merge=false"});
      auto w = World::create(s, Backend::Cuda);
      s.root.finish();
      for (int k = 0; k < 5; ++k) w->step();
      w->sync();
      w->set_timing(true);
      auto t0 = std::chrono::steady_clock::now();
      const int steps = 20;
      for (int k = 0; k < steps; ++k) w->step();
      w->sync();
      double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      PhaseTimes pt = w->phase_times();
      WorldStats st = w->stats();
      std::printf("%s, %lld particles: %.3f ms/step, adaptivity phase (detector + criterion + split) %.3f ms/step "
                  "(%.1f%%)\n",
                  det, (long long)st.count, total / steps, pt.adapt / steps, 100.0 * pt.adapt / total);
      EXPECT_GT(st.per_level[1], 0) << det << ": the detector flagged no surface to split";
    }
  }
}
