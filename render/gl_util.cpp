#include "render/gl_util.h"

#include <fmt/format.h>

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
  glNamedBufferData(b, GLsizeiptr(bytes > 0 ? bytes : 4), nullptr, GL_DYNAMIC_DRAW);
  uint32_t zero = 0;
  glClearNamedBufferData(b, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &zero);
  check_gl("render: buffer allocation");
  return Buffer(b);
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

}  // namespace render
