#include "render/egl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <fmt/format.h>

#include "render/gl.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <vector>

namespace render {
namespace {

std::mutex g_debug_mu;
std::vector<std::string> g_debug_problems;

bool debug_requested() {
  const char* e = std::getenv("SPINDRIFT_GL_DEBUG");
  return e != nullptr && e[0] != '\0' && std::strcmp(e, "0") != 0;
}

void APIENTRY debug_callback(GLenum source, GLenum type, GLuint id, GLenum severity, GLsizei length,
                               const GLchar* message, const void*) {
  (void)source;
  const bool problem = type == GL_DEBUG_TYPE_ERROR || type == GL_DEBUG_TYPE_UNDEFINED_BEHAVIOR ||
                       severity == GL_DEBUG_SEVERITY_HIGH;
  if (!problem) return;
  std::string msg = fmt::format("GL debug (type 0x{:x}, severity 0x{:x}, id {}): {}", unsigned(type),
                                unsigned(severity), id,
                                length >= 0 ? std::string(message, size_t(length)) : std::string(message));
  std::fprintf(stderr, "%s\n", msg.c_str());
  std::lock_guard<std::mutex> lock(g_debug_mu);
  if (g_debug_problems.size() < 1000) g_debug_problems.push_back(std::move(msg));
}

const char* egl_error_name(EGLint e) {
  switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: return "EGL error";
  }
}

std::string egl_err() {
  EGLint e = eglGetError();
  return fmt::format("{} (0x{:x})", egl_error_name(e), unsigned(e));
}

bool has_ext(const char* list, const char* name) {
  if (list == nullptr) return false;
  size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n)
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

struct Attempt {
  EGLDisplay dpy = EGL_NO_DISPLAY;
  EGLContext ctx = EGL_NO_CONTEXT;
  EGLSurface surf = EGL_NO_SURFACE;
  std::string desc;
};

// Initialise dpy and create a 4.5 (else 4.3) core context made current; on failure
// append the reason to why and return false (the display is terminated).
bool try_display(EGLDisplay dpy, const std::string& name, Attempt& out, std::string& why) {
  if (dpy == EGL_NO_DISPLAY) {
    why += fmt::format("\n  {}: no display ({})", name, egl_err());
    return false;
  }
  EGLint maj = 0, min = 0;
  if (!eglInitialize(dpy, &maj, &min)) {
    why += fmt::format("\n  {}: eglInitialize failed ({})", name, egl_err());
    return false;
  }
  auto fail = [&](const std::string& what) {
    why += fmt::format("\n  {}: {}", name, what);
    eglTerminate(dpy);
    return false;
  };
  if (!eglBindAPI(EGL_OPENGL_API)) return fail("eglBindAPI(EGL_OPENGL_API) failed (" + egl_err() + "): no desktop OpenGL");
  const char* exts = eglQueryString(dpy, EGL_EXTENSIONS);
  const bool surfaceless = has_ext(exts, "EGL_KHR_surfaceless_context");
  const EGLint cfg_attr[] = {EGL_SURFACE_TYPE, surfaceless ? 0 : EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                             EGL_NONE};
  EGLConfig cfg = nullptr;
  EGLint ncfg = 0;
  if (!eglChooseConfig(dpy, cfg_attr, &cfg, 1, &ncfg) || ncfg < 1)
    return fail("no EGL config with EGL_OPENGL_BIT (" + egl_err() + ")");
  EGLContext ctx = EGL_NO_CONTEXT;
  int got_major = 0, got_minor = 0;
  // EGL_CONTEXT_OPENGL_DEBUG is EGL 1.5; a display that refuses it gets a plain context.
  const bool want_debug = debug_requested() && (maj > 1 || (maj == 1 && min >= 5));
  for (int debug : {want_debug ? 1 : 0, 0}) {
    for (int minor : {5, 3}) {
      const EGLint ctx_attr[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, minor,
                                 EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                 debug ? EGL_CONTEXT_OPENGL_DEBUG : EGL_NONE, EGL_TRUE, EGL_NONE};
      ctx = eglCreateContext(dpy, cfg, EGL_NO_CONTEXT, ctx_attr);
      if (ctx != EGL_NO_CONTEXT) {
        got_major = 4;
        got_minor = minor;
        break;
      }
    }
    if (ctx != EGL_NO_CONTEXT || !debug) break;
  }
  if (ctx == EGL_NO_CONTEXT) return fail("no OpenGL 4.3 core context (" + egl_err() + ")");
  EGLSurface surf = EGL_NO_SURFACE;
  if (!surfaceless) {
    const EGLint pb[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
    surf = eglCreatePbufferSurface(dpy, cfg, pb);
    if (surf == EGL_NO_SURFACE) {
      eglDestroyContext(dpy, ctx);
      return fail("no surfaceless contexts and no pbuffer (" + egl_err() + ")");
    }
  }
  if (!eglMakeCurrent(dpy, surf, surf, ctx)) {
    std::string e = egl_err();
    if (surf != EGL_NO_SURFACE) eglDestroySurface(dpy, surf);
    eglDestroyContext(dpy, ctx);
    return fail("eglMakeCurrent failed (" + e + ")");
  }
  const char* vendor = eglQueryString(dpy, EGL_VENDOR);
  out.dpy = dpy;
  out.ctx = ctx;
  out.surf = surf;
  out.desc = fmt::format("EGL {}.{} {} ({}{}), OpenGL {}.{} core", maj, min, vendor ? vendor : "", name,
                         surfaceless ? ", surfaceless" : ", pbuffer", got_major, got_minor);
  return true;
}

}  // namespace

EglContext::EglContext() {
  std::string why;
  Attempt a;
  bool ok = try_display(eglGetDisplay(EGL_DEFAULT_DISPLAY), "EGL_DEFAULT_DISPLAY", a, why);
  if (!ok) {
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (has_ext(client, "EGL_MESA_platform_surfaceless")) {
      auto get_platform_display =
          reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
      if (get_platform_display != nullptr)
        ok = try_display(get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr),
                         "Mesa surfaceless platform", a, why);
      else
        why += "\n  Mesa surfaceless platform: eglGetPlatformDisplayEXT is not available";
    } else {
      why += "\n  Mesa surfaceless platform: EGL_MESA_platform_surfaceless is not offered (Mesa's EGL is missing)";
    }
  }
  if (!ok)
    throw RenderError(
        "render: no headless OpenGL 4.3+ context could be created through EGL:" + why +
        "\nOn a machine with an NVIDIA GPU the NVIDIA driver's EGL (libEGL_nvidia) is needed; without a GPU install "
        "Mesa's EGL and llvmpipe: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0");
  m_display = a.dpy;
  m_context = a.ctx;
  m_surface = a.surf;
  glGetIntegerv(GL_MAJOR_VERSION, &m_major);
  glGetIntegerv(GL_MINOR_VERSION, &m_minor);
  const GLubyte* r = glGetString(GL_RENDERER);
  m_renderer = r ? reinterpret_cast<const char*>(r) : "?";
  m_desc = a.desc + ": " + m_renderer;
  if (m_major > 0) m_desc += fmt::format(" (GL_VERSION {}.{})", m_major, m_minor);
  while (glGetError() != GL_NO_ERROR) {
  }
  if (debug_requested()) {
    glEnable(GL_DEBUG_OUTPUT);
    glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
    glDebugMessageCallback(debug_callback, nullptr);
    glDebugMessageControl(GL_DONT_CARE, GL_DONT_CARE, GL_DONT_CARE, 0, nullptr, GL_TRUE);
    while (glGetError() != GL_NO_ERROR) {
    }
    m_desc += ", GL debug output on";
  }
}

bool gl_debug_enabled() { return debug_requested(); }

std::vector<std::string> gl_debug_problems() {
  std::lock_guard<std::mutex> lock(g_debug_mu);
  return g_debug_problems;
}

EglContext::~EglContext() {
  auto dpy = static_cast<EGLDisplay>(m_display);
  if (dpy == EGL_NO_DISPLAY) return;
  eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (m_surface) eglDestroySurface(dpy, static_cast<EGLSurface>(m_surface));
  eglDestroyContext(dpy, static_cast<EGLContext>(m_context));
  // The display is not terminated: another context of this process may share it
  // (EGL displays are per process and reference counted only by some drivers).
}

void EglContext::make_current() const {
  auto ctx = static_cast<EGLContext>(m_context);
  if (eglGetCurrentContext() == ctx) return;
  auto surf = static_cast<EGLSurface>(m_surface);
  if (!eglMakeCurrent(static_cast<EGLDisplay>(m_display), surf, surf, ctx))
    throw RenderError("render: eglMakeCurrent failed (" + egl_err() + ")");
}

std::shared_ptr<EglContext> EglContext::shared() {
  static std::mutex mu;
  static std::weak_ptr<EglContext> cur;
  std::lock_guard<std::mutex> lock(mu);
  auto p = cur.lock();
  if (!p) {
    p = std::make_shared<EglContext>();
    cur = p;
  }
  return p;
}

void check_gl(const char* where) {
  std::string errs;
  for (int k = 0; k < 16; ++k) {
    GLenum e = glGetError();
    if (e == GL_NO_ERROR) break;
    const char* n = e == GL_INVALID_ENUM            ? "GL_INVALID_ENUM"
                    : e == GL_INVALID_VALUE         ? "GL_INVALID_VALUE"
                    : e == GL_INVALID_OPERATION     ? "GL_INVALID_OPERATION"
                    : e == GL_OUT_OF_MEMORY         ? "GL_OUT_OF_MEMORY"
                    : e == GL_INVALID_FRAMEBUFFER_OPERATION ? "GL_INVALID_FRAMEBUFFER_OPERATION"
                                                    : "GL error";
    errs += fmt::format("{}{} (0x{:x})", errs.empty() ? "" : ", ", n, unsigned(e));
  }
  if (!errs.empty()) throw RenderError(fmt::format("{}: OpenGL error {}", where, errs));
}

}  // namespace render
