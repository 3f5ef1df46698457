#include "render/fluid_renderer.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include "render/camera_math.h"
#include "render/egl_context.h"
#include "render/gl_util.h"

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

namespace render {
namespace {

const char* const kFullscreenVS = R"(#version 430 core
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)";

// 1. Sphere depth: nearest hit, view depth z (m). (After sphere_fragment_shader's prelude.)
const char* const kDepthFS = R"(
layout(location = 0) out float o_z;
layout(location = 1) out float o_level;
void main() {
  float z, disc;
  if (!sphere_hit(z, disc)) discard;
  o_z = z;
  o_level = float(v_level);
  gl_FragDepth = u_near / z;
}
)";

// 3. Thickness: additive chord lengths (all spheres, level-1 spheres).
const char* const kThicknessFS = R"(
layout(location = 0) out vec2 o_t;
void main() {
  float z, disc;
  if (!sphere_hit(z, disc)) discard;
  float chord = 2.0 * sqrt(disc);
  o_t = vec2(chord, v_level == 1 ? chord : 0.0);
}
)";

// 2. Curvature flow, van der Laan et al. 2009, Section 4. A pixel (x, y) with view depth
// z is the point (Wx z, Wy z, -z), Wx = (2x/Vx - 1)/Fx, so dWx/dx = Cx = 2/(Vx Fx) (and y).
// The unit normal is n = (-Cy z_x, -Cx z_y, Cx Cy z) / sqrt(D) with
//   D = Cy^2 z_x^2 + Cx^2 z_y^2 + Cx^2 Cy^2 z^2,
// and the mean curvature 2H = div n = (Cy E_x + Cx E_y) / D^(3/2) with
//   E_x = 1/2 z_x D_x - z_xx D,   E_y = 1/2 z_y D_y - z_yy D.
// For small slopes H ~ -(z_xx/Cx + z_yy/Cy) / (2z): moving z by -dt H is a diffusion
// whose explicit step is stable for dt <= z Cx Cy / (Cx + Cy); the step is that limit
// times u_step. Neighbours outside the fluid or beyond a depth jump of u_disc are
// replaced by the centre value, so derivatives across silhouettes are zero (Section 4.3).
const char* const kSmoothFS = R"(#version 430 core
uniform sampler2D u_z;
uniform vec2 u_c;     // Cx, Cy
uniform float u_step;
uniform float u_disc;
layout(location = 0) out float o_z;
// Size and centre value are passed in, not kept in globals (Mesa warns about globals
// written in main and read in a function, and the debug check fails on its warnings).
float at(ivec2 p, ivec2 size, float zc) {
  p = clamp(p, ivec2(0), size - 1);
  float v = texelFetch(u_z, p, 0).x;
  return (v > 0.0 && abs(v - zc) < u_disc) ? v : zc;
}
void main() {
  ivec2 sz = textureSize(u_z, 0);
  ivec2 p = ivec2(gl_FragCoord.xy);
  float zc = texelFetch(u_z, p, 0).x;
  if (zc <= 0.0) { o_z = 0.0; return; }
  float zl = at(p + ivec2(-1, 0), sz, zc), zr = at(p + ivec2(1, 0), sz, zc);
  float zd = at(p + ivec2(0, -1), sz, zc), zu = at(p + ivec2(0, 1), sz, zc);
  float zur = at(p + ivec2(1, 1), sz, zc), zul = at(p + ivec2(-1, 1), sz, zc);
  float zdr = at(p + ivec2(1, -1), sz, zc), zdl = at(p + ivec2(-1, -1), sz, zc);
  float cx = u_c.x, cy = u_c.y, z = zc;
  float z_x = 0.5 * (zr - zl), z_y = 0.5 * (zu - zd);
  float z_xx = zr - 2.0 * z + zl, z_yy = zu - 2.0 * z + zd;
  float z_xy = 0.25 * (zur - zul - zdr + zdl);
  float D = cy * cy * z_x * z_x + cx * cx * z_y * z_y + cx * cx * cy * cy * z * z;
  float D_x = 2.0 * (cy * cy * z_x * z_xx + cx * cx * z_y * z_xy + cx * cx * cy * cy * z * z_x);
  float D_y = 2.0 * (cy * cy * z_x * z_xy + cx * cx * z_y * z_yy + cx * cx * cy * cy * z * z_y);
  float E_x = 0.5 * z_x * D_x - z_xx * D;
  float E_y = 0.5 * z_y * D_y - z_yy * D;
  float H = (cy * E_x + cx * E_y) / (2.0 * D * sqrt(D));
  float dt = u_step * z * cx * cy / (cx + cy);
  o_z = z - dt * H;
}
)";

// Analytic background: sky gradient, checkered floor, the tank's far walls.
const char* const kCommonGLSL = R"(
uniform mat3 u_inv_rot;   // view -> world rotation
uniform vec3 u_eye;
uniform vec2 u_focal;
uniform vec2 u_size;
uniform int u_up;
uniform vec3 u_tank_min;
uniform vec3 u_tank_max;
uniform int u_tank;
uniform float u_cell;
uniform float u_fade;  // distance over which the outer floor fades (m)
vec3 view_dir(vec2 frag) {
  vec2 ndc = frag / u_size * 2.0 - 1.0;
  return normalize(vec3(ndc.x / u_focal.x, ndc.y / u_focal.y, -1.0));
}
float comp(vec3 v, int a) { return a == 0 ? v.x : (a == 1 ? v.y : v.z); }
vec3 sky(vec3 d) {
  float u = comp(d, u_up);
  return mix(vec3(0.86, 0.90, 0.95), vec3(0.32, 0.52, 0.84), clamp(u, 0.0, 1.0));
}
float checker(vec3 p, int a, int b) {
  return mod(floor(comp(p, a) / u_cell) + floor(comp(p, b) / u_cell), 2.0);
}
vec3 background(vec3 d) {
  int a = u_up == 0 ? 1 : 0, b = u_up == 2 ? 1 : 2;
  if (u_tank != 0) {
    vec3 inv = 1.0 / d;
    vec3 t0 = (u_tank_min - u_eye) * inv, t1 = (u_tank_max - u_eye) * inv;
    vec3 tn = min(t0, t1), tf = max(t0, t1);
    float tin = max(max(tn.x, tn.y), tn.z), tout = min(min(tf.x, tf.y), tf.z);
    if (tout > max(tin, 0.0)) {
      vec3 q = u_eye + tout * d;
      float eps = 1e-4 * max(1.0, length(u_tank_max - u_tank_min));
      if (abs(comp(q, u_up) - comp(u_tank_min, u_up)) < eps) {
        return mix(vec3(0.78, 0.80, 0.82), vec3(0.92, 0.93, 0.94), checker(q, a, b)) * 0.95;
      }
      // a far wall: light grey with a grid of the floor's cell size
      vec3 f = fract(q / u_cell);
      vec3 g = min(f, 1.0 - f);
      float line = 1.0;
      for (int k = 0; k < 3; ++k) if (g[k] < 0.02) line = 0.85;
      return vec3(0.80, 0.84, 0.88) * line;
    }
  }
  float du = comp(d, u_up);
  if (du < 0.0) {
    float t = (comp(u_tank_min, u_up) - comp(u_eye, u_up)) / du;
    if (t > 0.0) {
      vec3 q = u_eye + t * d;
      // outside the tank: coarser tiles (8 cells), fading into the horizon haze
      vec3 c = mix(vec3(0.45, 0.45, 0.47), vec3(0.60, 0.60, 0.62), mod(floor(comp(q, a) / (8.0 * u_cell)) + floor(comp(q, b) / (8.0 * u_cell)), 2.0));
      float fade = exp(-t / u_fade);
      return mix(sky(vec3(0.0)), c, fade);
    }
  }
  return sky(d);
}
)";

const char* const kBackgroundFSHead = R"(#version 430 core
layout(location = 0) out vec4 o_c;
)";
const char* const kBackgroundFSMain = R"(
void main() {
  vec3 d = u_inv_rot * view_dir(gl_FragCoord.xy);
  o_c = vec4(background(d), 1.0);
}
)";

const char* const kCompositeFSHead = R"(#version 430 core
layout(location = 0) out vec4 o_c;
uniform sampler2D u_zs;
uniform sampler2D u_thick;
uniform sampler2D u_bg;
uniform sampler2D u_level;  // level of the nearest particle per pixel
uniform vec3 u_absorb;
uniform vec3 u_color0;
uniform vec3 u_color1;
uniform int u_by_level;
uniform vec3 u_light;   // view space, unit
uniform float u_disc;
uniform float u_refract;
)";
const char* const kCompositeFSMain = R"(
vec3 vpos(vec2 frag, float z) {
  vec2 ndc = frag / u_size * 2.0 - 1.0;
  return vec3(ndc.x / u_focal.x * z, ndc.y / u_focal.y * z, -z);
}
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 sz = ivec2(u_size);
  vec3 bg = texelFetch(u_bg, p, 0).rgb;
  float z = texelFetch(u_zs, p, 0).x;
  if (z <= 0.0) { o_c = vec4(bg, 1.0); return; }
  vec3 pc = vpos(gl_FragCoord.xy, z);
  // one-sided differences, the smaller of the two (van der Laan et al., Section 4.4)
  vec3 dx = vec3(0.0), dy = vec3(0.0);
  float best = 1e30;
  for (int s = -1; s <= 1; s += 2) {
    ivec2 q = clamp(p + ivec2(s, 0), ivec2(0), sz - 1);
    float zq = texelFetch(u_zs, q, 0).x;
    if (zq > 0.0 && abs(zq - z) < best && abs(zq - z) < u_disc) {
      best = abs(zq - z);
      dx = float(s) * (vpos(vec2(q) + 0.5, zq) - pc);
    }
  }
  best = 1e30;
  for (int s = -1; s <= 1; s += 2) {
    ivec2 q = clamp(p + ivec2(0, s), ivec2(0), sz - 1);
    float zq = texelFetch(u_zs, q, 0).x;
    if (zq > 0.0 && abs(zq - z) < best && abs(zq - z) < u_disc) {
      best = abs(zq - z);
      dy = float(s) * (vpos(vec2(q) + 0.5, zq) - pc);
    }
  }
  vec3 n = cross(dx, dy);
  n = dot(n, n) > 0.0 ? normalize(n) : vec3(0.0, 0.0, 1.0);
  if (n.z < 0.0) n = -n;
  vec3 V = normalize(-pc);
  vec2 th = texelFetch(u_thick, p, 0).xy;
  float t = th.x;
  // Fresnel, Schlick's approximation with F0 = 0.02 (water)
  float F = 0.02 + 0.98 * pow(1.0 - max(dot(n, V), 0.0), 5.0);
  vec3 refl = sky(u_inv_rot * reflect(-V, n));
  // refraction: background displaced along the normal, Beer-Lambert absorption
  vec2 uv = (gl_FragCoord.xy + n.xy * u_refract * min(t, 0.2) * u_size.y) / u_size;
  vec3 behind = texture(u_bg, uv).rgb;
  vec3 base = u_color0;
  if (u_by_level != 0) {
    // level of the visible particles, averaged over 5 x 5 pixels of fluid
    float sum = 0.0, cnt = 0.0;
    for (int j = -2; j <= 2; ++j)
      for (int i = -2; i <= 2; ++i) {
        ivec2 q = clamp(p + ivec2(i, j), ivec2(0), sz - 1);
        if (texelFetch(u_zs, q, 0).x > 0.0) {
          sum += texelFetch(u_level, q, 0).x;
          cnt += 1.0;
        }
      }
    base = mix(u_color0, u_color1, cnt > 0.0 ? sum / cnt : 0.0);
  }
  vec3 T = exp(-u_absorb * t);
  vec3 refr = behind * T + base * (1.0 - T);
  vec3 Hh = normalize(u_light + V);
  float spec = pow(max(dot(n, Hh), 0.0), 80.0) * 0.7;
  o_c = vec4(clamp(mix(refr, refl, F) + vec3(spec), 0.0, 1.0), 1.0);
}
)";

}  // namespace

struct FluidRenderer::Gl {
  std::shared_ptr<EglContext> ctx;
  Program depth_prog, thick_prog, smooth_prog, bg_prog, comp_prog;
  VertexArray vao, empty;
  Buffer pos, rad, lev;
  size_t cap = 0;
  Texture z_raw, lvl, zbuf, z_a, z_b, thick, bg, out;
  Framebuffer f_depth, f_a, f_b, f_thick, f_bg, f_out;
  GLuint z_smoothed = 0;  // z_a or z_b after the last render
  int w = 0, h = 0;
  std::vector<int32_t> level_tmp;
};

FluidRenderer::FluidRenderer(const FluidRenderSettings& s) : m_settings(s), m_gl(std::make_unique<Gl>()) {
  Gl& g = *m_gl;
  try {
    g.ctx = EglContext::shared();
  } catch (const RenderError& e) {
    throw RenderError(std::string("fluid renderer: ") + e.what());
  }
  g.ctx->make_current();
  g.depth_prog = Program("fluid depth splats", kSphereVS, sphere_fragment_shader(kDepthFS).c_str());
  g.thick_prog = Program("fluid thickness splats", kSphereVS, sphere_fragment_shader(kThicknessFS).c_str());
  g.smooth_prog = Program("curvature flow", kFullscreenVS, kSmoothFS);
  const std::string bg_fs = std::string(kBackgroundFSHead) + kCommonGLSL + kBackgroundFSMain;
  g.bg_prog = Program("background", kFullscreenVS, bg_fs.c_str());
  const std::string comp_fs = std::string(kCompositeFSHead) + kCommonGLSL + kCompositeFSMain;
  g.comp_prog = Program("fluid shading", kFullscreenVS, comp_fs.c_str());
  GLuint v[2] = {0, 0};
  glCreateVertexArrays(2, v);
  g.vao = VertexArray(v[0]);
  g.empty = VertexArray(v[1]);
  check_gl("fluid renderer: set-up");
}

FluidRenderer::~FluidRenderer() {
  if (m_gl && m_gl->ctx) {
    try {
      m_gl->ctx->make_current();
    } catch (...) {
    }
  }
}

void FluidRenderer::render(const sph::FrameSnapshot& f, double h_ratio, const sph::CameraState& cam) {
  std::vector<float> radius(f.count());
  const double r_per_h = 1.0 / (2.0 * h_ratio);
  for (size_t i = 0; i < radius.size(); ++i) radius[i] = float(f.h[i] * r_per_h);
  render(f.position.data(), radius.data(), f.level.empty() ? nullptr : f.level.data(), f.count(), cam);
}

void FluidRenderer::render(const float* pos, const float* radius, const int8_t* level, size_t n,
                           const sph::CameraState& cam_in) {
  Gl& g = *m_gl;
  g.ctx->make_current();
  const FluidRenderSettings& s = m_settings;
  if (s.smoothing_iterations < 0) throw RenderError("fluid renderer: smoothing_iterations must be >= 0");
  if (!(s.smoothing_step > 0.f && s.smoothing_step <= 1.f))
    throw RenderError("fluid renderer: smoothing_step must lie in (0, 1] (a fraction of the stability limit)");
  if (!(s.radius_scale > 0.f)) throw RenderError("fluid renderer: radius_scale must be positive");
  sph::CameraState cam = cam_in;
  const int w = s.width > 0 ? s.width : cam.width, h = s.height > 0 ? s.height : cam.height;
  if (w <= 0 || h <= 0 || w > 16384 || h > 16384)
    throw RenderError(fmt::format("fluid renderer: image size {}x{} is out of range (1..16384)", w, h));
  const CameraFrame cf = camera_frame(cam);

  if (w != g.w || h != g.h) {
    g.z_raw = make_texture(GL_R32F, w, h);
    g.zbuf = make_texture(GL_DEPTH_COMPONENT32F, w, h);
    g.z_a = make_texture(GL_R32F, w, h);
    g.z_b = make_texture(GL_R32F, w, h);
    g.thick = make_texture(GL_RG32F, w, h);
    g.bg = make_texture(GL_RGBA8, w, h);
    glTextureParameteri(g.bg.id(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(g.bg.id(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    g.out = make_texture(GL_RGBA8, w, h);
    g.lvl = make_texture(GL_R32F, w, h);
    GLuint zl[2] = {g.z_raw.id(), g.lvl.id()};
    g.f_depth = make_framebuffer("fluid depth", zl, 2, g.zbuf.id());
    GLuint c = 0;
    c = g.z_a.id();
    g.f_a = make_framebuffer("fluid smoothing A", &c, 1, 0);
    c = g.z_b.id();
    g.f_b = make_framebuffer("fluid smoothing B", &c, 1, 0);
    c = g.thick.id();
    g.f_thick = make_framebuffer("fluid thickness", &c, 1, 0);
    c = g.bg.id();
    g.f_bg = make_framebuffer("fluid background", &c, 1, 0);
    c = g.out.id();
    g.f_out = make_framebuffer("fluid image", &c, 1, 0);
    g.w = w;
    g.h = h;
  }
  m_w = w;
  m_h = h;

  if (n > g.cap) {
    g.pos = make_buffer(12 * n);
    g.rad = make_buffer(4 * n);
    g.lev = make_buffer(4 * n);
    g.cap = n;
    GLuint vao = g.vao.id();
    glVertexArrayVertexBuffer(vao, 0, g.pos.id(), 0, 12);
    glVertexArrayAttribFormat(vao, 0, 3, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao, 0, 0);
    glEnableVertexArrayAttrib(vao, 0);
    glVertexArrayBindingDivisor(vao, 0, 1);
    glVertexArrayVertexBuffer(vao, 1, g.rad.id(), 0, 4);
    glVertexArrayAttribFormat(vao, 1, 1, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao, 1, 1);
    glEnableVertexArrayAttrib(vao, 1);
    glVertexArrayBindingDivisor(vao, 1, 1);
    glVertexArrayVertexBuffer(vao, 2, g.lev.id(), 0, 4);
    glVertexArrayAttribIFormat(vao, 2, 1, GL_INT, 0);
    glVertexArrayAttribBinding(vao, 2, 2);
    glEnableVertexArrayAttrib(vao, 2);
    glVertexArrayBindingDivisor(vao, 2, 1);
  }
  double rsum = 0;
  if (n > 0) {
    upload_checked(g.pos.id(), 12 * n, pos, "fluid renderer positions");
    upload_checked(g.rad.id(), 4 * n, radius, "fluid renderer radii");
    g.level_tmp.assign(n, 0);
    if (level)
      for (size_t i = 0; i < n; ++i) g.level_tmp[i] = level[i];
    upload_checked(g.lev.id(), 4 * n, g.level_tmp.data(), "fluid renderer levels");
    for (size_t i = 0; i < n; ++i) rsum += radius[i];
  }
  const float r_mean = n > 0 ? float(s.radius_scale * rsum / double(n)) : 0.01f;
  check_gl("fluid renderer: upload");

  const auto view = cf.view_matrix();
  const auto inv_rot = cf.inv_rotation();
  const double dist = std::sqrt((cam.eye[0] - cam.target[0]) * (cam.eye[0] - cam.target[0]) +
                                (cam.eye[1] - cam.target[1]) * (cam.eye[1] - cam.target[1]) +
                                (cam.eye[2] - cam.target[2]) * (cam.eye[2] - cam.target[2]));
  const float near = float(1e-3 * dist);
  const GLfloat zero[4] = {0, 0, 0, 0};
  glViewport(0, 0, w, h);
  glDisable(GL_CULL_FACE);
  glDisable(GL_SCISSOR_TEST);
  glDisable(GL_BLEND);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthRange(0.0, 1.0);
  for (const auto& [fbo, name] : {std::pair<GLuint, const char*>{g.f_depth.id(), "fluid depth"},
                                  {g.f_a.id(), "fluid smoothing A"}, {g.f_b.id(), "fluid smoothing B"},
                                  {g.f_thick.id(), "fluid thickness"}, {g.f_bg.id(), "fluid background"},
                                  {g.f_out.id(), "fluid image"}})
    require_complete(fbo, name);

  // 1. sphere depth
  glBindFramebuffer(GL_FRAMEBUFFER, g.f_depth.id());
  glClearBufferfv(GL_COLOR, 0, zero);
  glClearBufferfv(GL_COLOR, 1, zero);
  glDepthMask(GL_TRUE);
  glClearBufferfv(GL_DEPTH, 0, zero);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_GREATER);
  check_gl("fluid renderer: clears");
  for (const Program* p : {&g.depth_prog, &g.thick_prog}) {
    p->set_mat4("u_view", view.data());
    p->set("u_focal", float(cf.focal_x), float(cf.focal_y));
    p->set("u_radius_mul", s.radius_scale);
    p->set("u_near", near);
  }
  glBindVertexArray(g.vao.id());
  g.depth_prog.use();
  if (n > 0) glDrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, GLsizei(n));
  glDisable(GL_DEPTH_TEST);
  check_gl("fluid renderer: depth splats");

  // 3. thickness (additive, no depth test)
  glBindFramebuffer(GL_FRAMEBUFFER, g.f_thick.id());
  glClearBufferfv(GL_COLOR, 0, zero);
  glEnable(GL_BLEND);
  glBlendEquation(GL_FUNC_ADD);
  glBlendFunc(GL_ONE, GL_ONE);
  g.thick_prog.use();
  if (n > 0) glDrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, GLsizei(n));
  glDisable(GL_BLEND);
  glBindVertexArray(g.empty.id());
  check_gl("fluid renderer: splats");

  // 2. curvature flow, ping-pong z_raw -> z_a -> z_b -> z_a ...
  const float disc = 6.f * r_mean;
  glCopyImageSubData(g.z_raw.id(), GL_TEXTURE_2D, 0, 0, 0, 0, g.z_a.id(), GL_TEXTURE_2D, 0, 0, 0, 0, w, h, 1);
  const Program& sp = g.smooth_prog;
  sp.set("u_c", float(2.0 / (w * cf.focal_x)), float(2.0 / (h * cf.focal_y)));
  sp.set("u_step", s.smoothing_step);
  sp.set("u_disc", disc);
  sp.set("u_z", 0);
  sp.use();
  GLuint src = g.z_a.id();
  for (int it = 0; it < s.smoothing_iterations; ++it) {
    const bool to_b = src == g.z_a.id();
    glBindFramebuffer(GL_FRAMEBUFFER, to_b ? g.f_b.id() : g.f_a.id());
    glBindTextureUnit(0, src);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    src = to_b ? g.z_b.id() : g.z_a.id();
  }
  g.z_smoothed = src;
  check_gl("fluid renderer: curvature flow");

  // background and shading
  double lo = 1e300, hi = -1e300;
  bool tank = s.draw_tank;
  for (int a = 0; a < 3; ++a) {
    double e = s.tank_max[a] - s.tank_min[a];
    if (!(e > 0)) tank = false;
    if (a != s.up_axis) {
      lo = std::min(lo, e);
      hi = std::max(hi, e);
    }
  }
  const float cell = float(tank ? std::max(lo, 1e-6) / 8.0 : std::max(0.05, 0.1 * dist));
  for (const Program* p : {&g.bg_prog, &g.comp_prog}) {
    p->set_mat3("u_inv_rot", inv_rot.data());
    p->set("u_eye", float(cam.eye[0]), float(cam.eye[1]), float(cam.eye[2]));
    p->set("u_focal", float(cf.focal_x), float(cf.focal_y));
    p->set("u_size", float(w), float(h));
    p->set("u_up", s.up_axis);
    p->set("u_tank_min", float(s.tank_min[0]), float(s.tank_min[1]), float(s.tank_min[2]));
    p->set("u_tank_max", float(s.tank_max[0]), float(s.tank_max[1]), float(s.tank_max[2]));
    p->set("u_tank", tank ? 1 : 0);
    p->set("u_cell", cell);
    p->set("u_fade", float(3.0 * dist));
  }
  glBindFramebuffer(GL_FRAMEBUFFER, g.f_bg.id());
  g.bg_prog.use();
  glDrawArrays(GL_TRIANGLES, 0, 3);

  const Program& cp = g.comp_prog;
  cp.set("u_zs", 0);
  cp.set("u_thick", 1);
  cp.set("u_bg", 2);
  cp.set("u_level", 3);
  cp.set("u_absorb", s.absorption[0], s.absorption[1], s.absorption[2]);
  cp.set("u_color0", s.fluid_color[0], s.fluid_color[1], s.fluid_color[2]);
  cp.set("u_color1", s.level1_color[0], s.level1_color[1], s.level1_color[2]);
  cp.set("u_by_level", s.color_by_level ? 1 : 0);
  {
    // light from above and behind the camera's right shoulder, in view space
    Eigen::Vector3d lw(0.3, 1.0, 0.4);
    if (s.up_axis != 1) std::swap(lw[1], lw[s.up_axis]);
    const Eigen::Vector3d l = (cf.rotation() * lw).normalized();
    cp.set("u_light", float(l.x()), float(l.y()), float(l.z()));
  }
  cp.set("u_disc", disc);
  cp.set("u_refract", 0.05f);
  glBindFramebuffer(GL_FRAMEBUFFER, g.f_out.id());
  glBindTextureUnit(0, g.z_smoothed);
  glBindTextureUnit(1, g.thick.id());
  glBindTextureUnit(2, g.bg.id());
  glBindTextureUnit(3, g.lvl.id());
  cp.use();
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
  glUseProgram(0);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glFinish();
  check_gl("fluid renderer: shading");
}

namespace {
template <class T>
std::vector<T> read_tex(GLuint tex, int w, int h, GLenum fmt, GLenum type, int comps, const char* what) {
  std::vector<T> out(size_t(w) * size_t(h) * size_t(comps));
  if (out.empty()) return out;
  reset_pixel_store();
  glGetTextureImage(tex, 0, fmt, type, GLsizei(out.size() * sizeof(T)), out.data());
  check_gl(what);
  return out;
}
}  // namespace

std::vector<float> FluidRenderer::depth() const {
  m_gl->ctx->make_current();
  return read_tex<float>(m_gl->z_raw.id(), m_w, m_h, GL_RED, GL_FLOAT, 1, "fluid renderer: reading depth");
}

std::vector<float> FluidRenderer::smoothed_depth() const {
  m_gl->ctx->make_current();
  return read_tex<float>(m_gl->z_smoothed, m_w, m_h, GL_RED, GL_FLOAT, 1, "fluid renderer: reading smoothed depth");
}

std::vector<float> FluidRenderer::thickness() const {
  m_gl->ctx->make_current();
  auto rg = read_tex<float>(m_gl->thick.id(), m_w, m_h, GL_RG, GL_FLOAT, 2, "fluid renderer: reading thickness");
  std::vector<float> t(rg.size() / 2);
  for (size_t i = 0; i < t.size(); ++i) t[i] = rg[2 * i];
  return t;
}

std::vector<uint8_t> FluidRenderer::silhouette() const {
  auto z = depth();
  std::vector<uint8_t> m(z.size());
  for (size_t i = 0; i < z.size(); ++i) m[i] = z[i] > 0.f ? 1 : 0;
  return m;
}

std::vector<uint8_t> FluidRenderer::rgba() const {
  m_gl->ctx->make_current();
  auto px = read_tex<uint8_t>(m_gl->out.id(), m_w, m_h, GL_RGBA, GL_UNSIGNED_BYTE, 4, "fluid renderer: reading image");
  std::vector<uint8_t> flipped(px.size());
  const size_t row = size_t(m_w) * 4;
  for (int y = 0; y < m_h; ++y) std::memcpy(&flipped[size_t(y) * row], &px[size_t(m_h - 1 - y) * row], row);
  return flipped;
}

void FluidRenderer::write_png(const std::string& path) const {
  if (m_w == 0) throw RenderError("fluid renderer: nothing rendered yet, cannot write " + path);
  auto px = rgba();
  write_png_rgba(path, m_w, m_h, px.data());
}

void write_png_rgba(const std::string& path, int w, int h, const uint8_t* rgba) {
  const std::string tmp = path + ".tmp";
  if (!stbi_write_png(tmp.c_str(), w, h, 4, rgba, w * 4))
    throw RenderError("render: cannot write PNG '" + path + "' (is the directory writable?)");
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw RenderError("render: cannot rename '" + tmp + "' to '" + path + "'");
  }
}

}  // namespace render
