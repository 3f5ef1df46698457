// Helper of test_render (EglMissing): creates the shared EGL context, the screen-space
// detector and the fluid renderer, and prints each one's error. test_render runs it
// with EGL pointed at a vendor library that does not exist, where all three must fail
// with the library's message. Exit code: number of the three that failed.
#include <cstdio>

#include "core/config/params.h"
#include "render/egl_context.h"
#include "render/fluid_renderer.h"
#include "render/screen_space_detector.h"

int main() {
  int failed = 0;
  try {
    render::EglContext ctx;
    std::printf("context: ok: %s\n", ctx.description().c_str());
  } catch (const std::exception& e) {
    std::printf("context: %s\n", e.what());
    ++failed;
  }
  try {
    sph::Params p(sph::parse_toml("", "probe.toml"), "strategies.surface", "probe.toml");
    render::ScreenSpaceDetector d(p, sph::Backend::Cpu);
    std::printf("detector: ok\n");
  } catch (const std::exception& e) {
    std::printf("detector: %s\n", e.what());
    ++failed;
  }
  try {
    render::FluidRenderer r;
    std::printf("renderer: ok\n");
  } catch (const std::exception& e) {
    std::printf("renderer: %s\n", e.what());
    ++failed;
  }
  return failed;
}
