// Small RAII owners for GL objects and the shader helpers used by the surface detector
// and the fluid renderer. Every helper throws RenderError with the shader's name and
// the driver's log on failure. A GL context must be current.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>

#include "render/gl.h"

namespace render {

// A linked program from vertex+fragment or from a compute shader.
class Program {
 public:
  Program() = default;
  Program(const std::string& name, const char* vs, const char* fs);  // graphics
  Program(const std::string& name, const char* cs);                  // compute
  ~Program();
  Program(Program&& o) noexcept : m_id(std::exchange(o.m_id, 0)), m_name(std::move(o.m_name)) {}
  Program& operator=(Program&& o) noexcept;
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;

  GLuint id() const { return m_id; }
  void use() const { glUseProgram(m_id); }
  GLint loc(const char* uniform) const;  // -1 when the uniform is unused (optimised out)
  void set(const char* u, float v) const { glProgramUniform1f(m_id, loc(u), v); }
  void set(const char* u, int v) const { glProgramUniform1i(m_id, loc(u), v); }
  void set(const char* u, unsigned v) const { glProgramUniform1ui(m_id, loc(u), v); }
  void set(const char* u, float a, float b) const { glProgramUniform2f(m_id, loc(u), a, b); }
  void set(const char* u, float a, float b, float c) const { glProgramUniform3f(m_id, loc(u), a, b, c); }
  void set_ivec2(const char* u, int a, int b) const { glProgramUniform2i(m_id, loc(u), a, b); }
  void set_mat4(const char* u, const float* m) const { glProgramUniformMatrix4fv(m_id, loc(u), 1, GL_FALSE, m); }
  void set_mat3(const char* u, const float* m) const { glProgramUniformMatrix3fv(m_id, loc(u), 1, GL_FALSE, m); }

 private:
  GLuint m_id = 0;
  std::string m_name;
};

// A generic GL name with its deleter (buffers, textures, framebuffers, vertex arrays).
template <void (*Del)(GLsizei, const GLuint*)>
class GlName {
 public:
  GlName() = default;
  explicit GlName(GLuint id) : m_id(id) {}
  ~GlName() { reset(); }
  GlName(GlName&& o) noexcept : m_id(std::exchange(o.m_id, 0)) {}
  GlName& operator=(GlName&& o) noexcept {
    if (this != &o) {
      reset();
      m_id = std::exchange(o.m_id, 0);
    }
    return *this;
  }
  GlName(const GlName&) = delete;
  GlName& operator=(const GlName&) = delete;
  void reset() {
    if (m_id) Del(1, &m_id);
    m_id = 0;
  }
  GLuint id() const { return m_id; }
  explicit operator bool() const { return m_id != 0; }

 private:
  GLuint m_id = 0;
};

inline void del_buffers(GLsizei n, const GLuint* p) { glDeleteBuffers(n, p); }
inline void del_textures(GLsizei n, const GLuint* p) { glDeleteTextures(n, p); }
inline void del_framebuffers(GLsizei n, const GLuint* p) { glDeleteFramebuffers(n, p); }
inline void del_vertex_arrays(GLsizei n, const GLuint* p) { glDeleteVertexArrays(n, p); }
using Buffer = GlName<del_buffers>;
using Texture = GlName<del_textures>;
using Framebuffer = GlName<del_framebuffers>;
using VertexArray = GlName<del_vertex_arrays>;

// Immutable 2D texture (nearest filtering, clamp to edge) of the given internal format.
Texture make_texture(GLenum internal_format, int w, int h);
// Buffer with mutable storage of `bytes` (GL_DYNAMIC_DRAW), zero filled from host memory
// at allocation (glNamedBufferData with data; no GPU-side glClearBufferData that a
// following upload could race with).
Buffer make_buffer(size_t bytes);
// glNamedBufferSubData of host data, then reads the first and last (up to) 16 bytes back
// (copied on the GPU) and compares them with the source. On NVIDIA's EGL driver the position
// buffer read as zero after such an upload (every particle at the origin; cause not yet
// confirmed there, see docs/render.md); a mismatch is
// retried once after glFinish (with a warning on stderr) and otherwise throws RenderError
// naming `what`. Costs one small synchronous read-back.
void upload_checked(GLuint buffer, size_t bytes, const void* data, const char* what);
// Throws RenderError when the framebuffer is not complete for drawing (checked per pass).
void require_complete(GLuint fbo, const char* name);
// Sets pack/unpack alignment to 1 and row length/skips to 0 (read-backs of any width).
void reset_pixel_store();
// Framebuffer with colour attachments 0..n-1 and an optional depth texture; checks
// completeness (RenderError names the status).
Framebuffer make_framebuffer(const char* name, const GLuint* colors, int ncolors, GLuint depth);

// Shared GLSL: sphere impostor vertex shader (one instanced quad per particle, facing
// the eye ray through the centre and just covering the sphere's tangent cone).
// Attributes: location 0 vec3 position (world), 1 float radius (m), 2 int level (optional).
extern const char* const kSphereVS;
// A fragment shader for kSphereVS's splats: the version line, the vertex shader's
// outputs (v_vpos, v_center, v_r, v_id, v_level), uniform u_near and the exact ray-sphere
// intersection `bool sphere_hit(out float z, out float disc)` (false when the pixel's ray
// misses the sphere or its nearest hit lies before the near plane; else z, the view depth
// of the nearest hit, and disc = (chord / 2)^2), followed by `body`: outputs and main().
std::string sphere_fragment_shader(const char* body);

}  // namespace render
