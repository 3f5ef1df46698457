// The C API's OpenGL path with a real context: a headless EGL context (Mesa llvmpipe's
// surfaceless platform here, any EGL device elsewhere), a buffer object registered with
// spd_world_gl_register_buffer and filled by spd_world_gl_update, read back with
// glGetBufferSubData and compared with spd_world_read_particles. The engine resolves GL
// through the eglGetProcAddress we hand it; only this test links EGL. Skipped (with the
// reason) where no EGL display can be initialised.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "spindrift.h"

namespace {

constexpr unsigned kArrayBuffer = 0x8892, kArrayBufferBinding = 0x8894;

struct Gl {
  void (*GenBuffers)(int, unsigned*);
  void (*DeleteBuffers)(int, const unsigned*);
  void (*BindBuffer)(unsigned, unsigned);
  void (*GetBufferSubData)(unsigned, ptrdiff_t, ptrdiff_t, void*);
  void (*GetIntegerv)(unsigned, int*);
};

struct Context {
  EGLDisplay dpy = EGL_NO_DISPLAY;
  EGLContext ctx = EGL_NO_CONTEXT;
  std::string why;
  bool init() {
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display) dpy = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLint maj = 0, min = 0;
    if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, &maj, &min)) {
      dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);
      if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, &maj, &min)) {
        why = "no EGL display could be initialised";
        return false;
      }
    }
    if (!eglBindAPI(EGL_OPENGL_API)) {
      why = "eglBindAPI(EGL_OPENGL_API) failed";
      return false;
    }
    const EGLint cfg_attr[] = {EGL_SURFACE_TYPE, 0, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};  // no window
    EGLConfig cfg;
    EGLint n = 0;
    if (!eglChooseConfig(dpy, cfg_attr, &cfg, 1, &n) || n < 1) {
      why = "no EGL config with desktop OpenGL";
      return false;
    }
    ctx = eglCreateContext(dpy, cfg, EGL_NO_CONTEXT, nullptr);
    if (ctx == EGL_NO_CONTEXT || !eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
      why = "no current surfaceless OpenGL context";
      return false;
    }
    return true;
  }
  ~Context() {
    if (ctx != EGL_NO_CONTEXT) {
      eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(dpy, ctx);
    }
    // The display is not terminated, as in render/egl_context.cpp. Terminating it makes
    // Mesa unload its driver with 128 bytes of its own still allocated, which LeakSanitizer
    // then reports from an "<unknown module>" (Debian 12's Mesa, CI's ASan stage).
  }
};

void* get_proc(const char* name) { return reinterpret_cast<void*>(eglGetProcAddress(name)); }

template <class F>
F load(const char* name) {
  return reinterpret_cast<F>(get_proc(name));
}

}  // namespace

TEST(ApiGl, BufferHoldsTheParticlesAfterEachUpdate) {
  Context c;
  if (!c.init()) GTEST_SKIP() << "OpenGL not available: " << c.why;
  Gl gl{load<decltype(Gl::GenBuffers)>("glGenBuffers"), load<decltype(Gl::DeleteBuffers)>("glDeleteBuffers"),
        load<decltype(Gl::BindBuffer)>("glBindBuffer"), load<decltype(Gl::GetBufferSubData)>("glGetBufferSubData"),
        load<decltype(Gl::GetIntegerv)>("glGetIntegerv")};
  ASSERT_TRUE(gl.GenBuffers && gl.BindBuffer && gl.GetBufferSubData && gl.GetIntegerv);

  const char* scene =
      "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n[resolution]\nspacing = 0.02\n"
      "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n[physics]\nsound_speed = 10.0\n";
  spd_create_options o;
  spd_create_options_init(&o);
  o.backend = SPD_BACKEND_CPU;
  spd_world* w = nullptr;
  ASSERT_EQ(spd_world_create_from_string(scene, "gl", &o, &w), SPD_OK) << spd_last_error();

  unsigned buf[2] = {0, 0};
  gl.GenBuffers(2, buf);
  gl.BindBuffer(kArrayBuffer, buf[1]);  // the host's binding must survive the engine's upload
  ASSERT_EQ(spd_world_gl_register_buffer(w, get_proc, buf[0]), SPD_OK) << spd_last_error();
  int bound = 0;
  gl.GetIntegerv(kArrayBufferBinding, &bound);
  EXPECT_EQ(unsigned(bound), buf[1]);

  for (int round = 0; round < 2; ++round) {
    for (int i = 0; i < 5; ++i) ASSERT_EQ(spd_world_step(w), SPD_OK);
    ASSERT_EQ(spd_world_gl_update(w), SPD_OK) << spd_last_error();
    int64_t n = 0;
    ASSERT_EQ(spd_world_gl_vertex_count(w, &n), SPD_OK);
    ASSERT_EQ(n, 125);
    std::vector<float> pos(3 * n), gpu(4 * n, -1.f);
    std::vector<int8_t> lvl(n);
    ASSERT_EQ(spd_world_read_particles(w, pos.data(), nullptr, lvl.data(), nullptr, n, &n), SPD_OK);
    gl.BindBuffer(kArrayBuffer, buf[0]);
    gl.GetBufferSubData(kArrayBuffer, 0, ptrdiff_t(gpu.size() * sizeof(float)), gpu.data());
    gl.BindBuffer(kArrayBuffer, buf[1]);
    for (int64_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) ASSERT_EQ(gpu[4 * i + a], pos[3 * i + a]) << "particle " << i;
      ASSERT_EQ(gpu[4 * i + 3], float(lvl[i]));
    }
  }
  EXPECT_EQ(spd_world_gl_register_buffer(w, nullptr, 0), SPD_OK);  // unregister
  EXPECT_EQ(spd_world_gl_update(w), SPD_ERR_INVALID_ARGUMENT);
  gl.DeleteBuffers(2, buf);
  spd_world_destroy(w);
}
