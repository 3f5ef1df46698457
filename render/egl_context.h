// Headless OpenGL through EGL, with no window and no X server. The context is an
// OpenGL 4.3+ core context (compute shaders, SSBOs); everything is drawn into
// framebuffer objects. Display choice, in order:
//   1. eglGetDisplay(EGL_DEFAULT_DISPLAY): the NVIDIA EGL driver on the GPU machine;
//   2. eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA): Mesa (llvmpipe) on machines
//      without a GPU, so that the same code and tests run in CI.
// A display that initialises but cannot give a 4.3 core context is skipped. When none
// works, the constructor throws RenderError naming what is missing and what to install.
#pragma once
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace render {

// Any failure of the render library: no EGL display or context, a shader that does not
// compile, a GL error, an unreadable frame, a PNG that cannot be written.
class RenderError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class EglContext {
 public:
  EglContext();  // creates and makes current; throws RenderError
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  // Make this context current on the calling thread (cheap when it already is).
  void make_current() const;

  const std::string& description() const { return m_desc; }  // "EGL 1.5 (Mesa surfaceless): llvmpipe ..., OpenGL 4.5"
  const std::string& renderer() const { return m_renderer; }   // GL_RENDERER
  int gl_major() const { return m_major; }
  int gl_minor() const { return m_minor; }

  // One context per process, created on first use and shared by the surface detector
  // and the renderers (they make it current before each use).
  static std::shared_ptr<EglContext> shared();

 private:
  void* m_display = nullptr;  // EGLDisplay
  void* m_context = nullptr;  // EGLContext
  void* m_surface = nullptr;  // EGLSurface (1x1 pbuffer when surfaceless is unsupported)
  std::string m_desc, m_renderer;
  int m_major = 0, m_minor = 0;
};

// GL debug output (KHR_debug, core in 4.3). With SPINDRIFT_GL_DEBUG=1 in the environment when
// the context is created, the context is a debug context, GL_DEBUG_OUTPUT_SYNCHRONOUS is on
// and every message of type error or undefined behaviour, or of high severity, is printed
// to stderr and kept; the tests fail when any was kept. Off by default (no cost).
bool gl_debug_enabled();
std::vector<std::string> gl_debug_problems();  // messages kept so far (this process)

// Throws RenderError "<where>: OpenGL error GL_INVALID_OPERATION (0x502)" when the GL
// error flag is set (all pending errors are drained and listed).
void check_gl(const char* where);

}  // namespace render
