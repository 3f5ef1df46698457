#include "render/gl_util.h"

#include <fmt/format.h>

#include <cstdio>
#include <cstring>
#include <vector>

#include "render/egl_context.h"

namespace render {
namespace {

GLuint compile(const std::string& name, GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint n = 0;
    glGetShaderiv(s, GL_INFO_LOG_LENGTH, &n);
    std::string log(size_t(n > 0 ? n : 1), '\0');
    glGetShaderInfoLog(s, n, nullptr, log.data());
    glDeleteShader(s);
    const char* kind = type == GL_VERTEX_SHADER ? "vertex" : type == GL_FRAGMENT_SHADER ? "fragment" : "compute";
    throw RenderError(fmt::format("render: {} shader of '{}' does not compile:\n{}", kind, name, log.c_str()));
  }
  return s;
}

GLuint link(const std::string& name, const std::vector<GLuint>& shaders) {
  GLuint p = glCreateProgram();
  for (GLuint s : shaders) glAttachShader(p, s);
  glLinkProgram(p);
  for (GLuint s : shaders) glDeleteShader(s);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint n = 0;
    glGetProgramiv(p, GL_INFO_LOG_LENGTH, &n);
    std::string log(size_t(n > 0 ? n : 1), '\0');
    glGetProgramInfoLog(p, n, nullptr, log.data());
    glDeleteProgram(p);
    throw RenderError(fmt::format("render: program '{}' does not link:\n{}", name, log.c_str()));
  }
  return p;
}

}  // namespace

Program::Program(const std::string& name, const char* vs, const char* fs) : m_name(name) {
  m_id = link(name, {compile(name, GL_VERTEX_SHADER, vs), compile(name, GL_FRAGMENT_SHADER, fs)});
}

Program::Program(const std::string& name, const char* cs) : m_name(name) {
  m_id = link(name, {compile(name, GL_COMPUTE_SHADER, cs)});
}

Program::~Program() {
  if (m_id) glDeleteProgram(m_id);
}

Program& Program::operator=(Program&& o) noexcept {
  if (this != &o) {
    if (m_id) glDeleteProgram(m_id);
    m_id = std::exchange(o.m_id, 0);
    m_name = std::move(o.m_name);
  }
  return *this;
}

GLint Program::loc(const char* uniform) const { return glGetUniformLocation(m_id, uniform); }

Texture make_texture(GLenum internal_format, int w, int h) {
  GLuint t = 0;
  glCreateTextures(GL_TEXTURE_2D, 1, &t);
  glTextureStorage2D(t, 1, internal_format, w, h);
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  check_gl("render: texture allocation");
  return Texture(t);
}

Buffer make_buffer(size_t bytes) {
  GLuint b = 0;
  glCreateBuffers(1, &b);
  const size_t n = bytes > 0 ? bytes : 4;
  const std::vector<uint8_t> zeros(n, 0);
  glNamedBufferData(b, GLsizeiptr(n), zeros.data(), GL_DYNAMIC_DRAW);
  check_gl("render: buffer allocation");
  GLint64 size = 0;
  glGetNamedBufferParameteri64v(b, GL_BUFFER_SIZE, &size);
  if (size != GLint64(n)) {
    glDeleteBuffers(1, &b);
    throw RenderError(fmt::format("render: buffer allocation of {} bytes gave {} bytes", n, (long long)size));
  }
  return Buffer(b);
}

namespace {
// Compares the first and last (up to) 16 bytes of the buffer with the source. The bytes are
// first copied on the GPU (glCopyNamedBufferSubData) into a scratch buffer, so what is
// compared is what the GPU sees, not a driver's host shadow copy.
bool upload_matches(GLuint buffer, size_t bytes, const void* data) {
  const size_t k = bytes < 16 ? bytes : 16;
  GLuint scratch = 0;
  glCreateBuffers(1, &scratch);
  glNamedBufferData(scratch, 32, nullptr, GL_STREAM_READ);
  glCopyNamedBufferSubData(buffer, scratch, 0, 0, GLsizeiptr(k));
  glCopyNamedBufferSubData(buffer, scratch, GLintptr(bytes - k), 16, GLsizeiptr(k));
  uint8_t got[32];
  glGetNamedBufferSubData(scratch, 0, 32, got);
  glDeleteBuffers(1, &scratch);
  const auto* src = static_cast<const uint8_t*>(data);
  return std::memcmp(got, src, k) == 0 && std::memcmp(got + 16, src + (bytes - k), k) == 0;
}

std::string renderer_name() {
  const GLubyte* r = glGetString(GL_RENDERER);
  return r ? reinterpret_cast<const char*>(r) : "?";
}
}  // namespace

void upload_checked(GLuint buffer, size_t bytes, const void* data, const char* what) {
  if (bytes == 0) return;
  glNamedBufferSubData(buffer, 0, GLsizeiptr(bytes), data);
  check_gl(what);
  if (upload_matches(buffer, bytes, data)) return;
  static bool warned = false;
  if (!warned) {
    warned = true;
    std::fprintf(stderr, "warning: render: upload of %s (%zu bytes) did not reach the GL buffer; retrying after glFinish\n",
                 what, bytes);
  }
  glFinish();
  glNamedBufferSubData(buffer, 0, GLsizeiptr(bytes), data);
  glFinish();
  check_gl(what);
  if (!upload_matches(buffer, bytes, data))
    throw RenderError(fmt::format("render: upload of {} ({} bytes) into GL buffer {} did not take effect: the buffer "
                                  "reads back different bytes (a GL driver problem; GL: {})",
                                  what, bytes, buffer, renderer_name()));
}

void require_complete(GLuint fbo, const char* name) {
  const GLenum st = glCheckNamedFramebufferStatus(fbo, GL_DRAW_FRAMEBUFFER);
  if (st != GL_FRAMEBUFFER_COMPLETE)
    throw RenderError(fmt::format("render: framebuffer '{}' is incomplete before drawing (status 0x{:x})", name, unsigned(st)));
}

void reset_pixel_store() {
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
  glPixelStorei(GL_PACK_SKIP_ROWS, 0);
  glPixelStorei(GL_PACK_SKIP_PIXELS, 0);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  glPixelStorei(GL_UNPACK_SKIP_ROWS, 0);
  glPixelStorei(GL_UNPACK_SKIP_PIXELS, 0);
}

Framebuffer make_framebuffer(const char* name, const GLuint* colors, int ncolors, GLuint depth) {
  GLuint f = 0;
  glCreateFramebuffers(1, &f);
  GLenum bufs[8];
  for (int i = 0; i < ncolors; ++i) {
    glNamedFramebufferTexture(f, GL_COLOR_ATTACHMENT0 + i, colors[i], 0);
    bufs[i] = GL_COLOR_ATTACHMENT0 + i;
  }
  glNamedFramebufferDrawBuffers(f, ncolors, bufs);
  if (depth) glNamedFramebufferTexture(f, GL_DEPTH_ATTACHMENT, depth, 0);
  GLenum st = glCheckNamedFramebufferStatus(f, GL_FRAMEBUFFER);
  if (st != GL_FRAMEBUFFER_COMPLETE) {
    glDeleteFramebuffers(1, &f);
    throw RenderError(fmt::format("render: framebuffer '{}' is incomplete (status 0x{:x})", name, unsigned(st)));
  }
  check_gl(name);
  return Framebuffer(f);
}

// Sphere impostors. A sphere of radius r whose centre c lies at distance d from the eye
// subtends the cone of half-angle asin(r/d); the square perpendicular to the eye ray
// through c with half-size r d / sqrt(d^2 - r^2) contains that cone's cross-section,
// so the ray cast in the fragment shader sees the whole sphere and nothing is clipped.
// Clip z is 0 for every vertex (depth comes from gl_FragDepth), so only w > 0 clips:
// geometry behind the eye is dropped and there is no far plane.
const char* const kSphereVS = R"(#version 430 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in float a_radius;
layout(location = 2) in int a_level;
uniform mat4 u_view;
uniform vec2 u_focal;   // projection scale (x, y): ndc = focal * xy / -z
uniform float u_radius_mul;  // sphere radius = a_radius * u_radius_mul
out vec3 v_vpos;
flat out vec3 v_center;
flat out float v_r;
flat out uint v_id;
flat out int v_level;
void main() {
  vec3 c = (u_view * vec4(a_pos, 1.0)).xyz;
  float r = a_radius * u_radius_mul;
  float d = length(c);
  v_center = c;
  v_r = r;
  v_id = uint(gl_InstanceID);
  v_level = a_level;
  if (!(r > 0.0) || d <= r * 1.0001) {  // no size, or the eye inside the sphere: skip
    gl_Position = vec4(0.0, 0.0, 0.0, -1.0);
    v_vpos = vec3(0.0);
    return;
  }
  vec3 w = c / d;
  vec3 a = abs(w.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
  vec3 u = normalize(cross(a, w));
  vec3 v = cross(w, u);
  float s = 1.02 * r * d / sqrt(d * d - r * r);
  vec2 k = vec2((gl_VertexID & 1) != 0 ? 1.0 : -1.0, (gl_VertexID & 2) != 0 ? 1.0 : -1.0);
  vec3 p = c + (k.x * u + k.y * v) * s;
  v_vpos = p;
  gl_Position = vec4(u_focal.x * p.x, u_focal.y * p.y, 0.0, -p.z);
}
)";

std::string sphere_fragment_shader(const char* body) {
  return std::string(R"(#version 430 core
in vec3 v_vpos;
flat in vec3 v_center;
flat in float v_r;
flat in uint v_id;
flat in int v_level;
uniform float u_near;
bool sphere_hit(out float z, out float disc) {
  vec3 dir = normalize(v_vpos);  // the ray from the eye through this pixel of the splat
  float b = dot(dir, v_center);
  disc = b * b - (dot(v_center, v_center) - v_r * v_r);
  if (disc < 0.0) return false;
  z = -(dir.z * (b - sqrt(disc)));
  return !(z < u_near);
}
)") + body;
}

}  // namespace render
