#include "render/screen_space_detector.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "render/camera_math.h"
#include "render/egl_context.h"
#include "render/gl_util.h"
#if defined(SPINDRIFT_HAVE_CUDA)
#include "render/gl_cuda_interop.h"
#endif

namespace render {
namespace {

// Fragment shader of the ID pass (after sphere_fragment_shader's prelude): exact
// ray-sphere hit, particle index + 1 and the view depth of the hit; the depth test keeps
// the nearest (gl_FragDepth = near / z, GREATER).
const char* const kIdFS = R"(
layout(location = 0) out uint o_id;
layout(location = 1) out float o_depth;
void main() {
  float z, disc;
  if (!sphere_hit(z, disc)) discard;
  o_id = v_id + 1u;
  o_depth = z;
  gl_FragDepth = u_near / z;
}
)";

// Pass over the pixels: every particle whose index is in the ID image is visible.
const char* const kVisibleCS = R"(#version 430 core
layout(local_size_x = 16, local_size_y = 16) in;
layout(r32ui, binding = 0) readonly uniform uimage2D u_ids;
layout(std430, binding = 2) buffer Vis { uint vis[]; };
uniform ivec2 u_size;
void main() {
  ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (p.x >= u_size.x || p.y >= u_size.y) return;
  uint id = imageLoad(u_ids, p).x;
  if (id != 0u) vis[id - 1u] = 1u;
}
)";

// Pass over the particles, four per invocation: visible, or centre inside the frustum
// and within the band behind the visible surface; the four flags are packed into one
// word, byte k for particle 4w + k (the layout of an int8 array on little-endian hosts
// and GPUs), so that the word buffer is copied into P.surface as it is.
const char* const kFlagsCS = R"(#version 430 core
layout(local_size_x = 128) in;
layout(std430, binding = 0) readonly buffer Pos { float pos[]; };
layout(std430, binding = 1) readonly buffer Rad { float hsup[]; };
layout(std430, binding = 2) readonly buffer Vis { uint vis[]; };
layout(std430, binding = 3) writeonly buffer Flags { uint flags[]; };
layout(r32f, binding = 1) readonly uniform image2D u_depth;
uniform mat4 u_view;
uniform vec2 u_focal;
uniform ivec2 u_size;
uniform uint u_n;
uniform float u_radius_mul;  // impostor radius per unit of h
uniform float u_band_mul;    // band (m) per unit of h
uniform float u_band_m;      // band (m)
uniform float u_near;
void main() {
  uint w = gl_GlobalInvocationID.x;
  uint first = w * 4u;
  if (first >= u_n) return;
  uint bits = 0u;
  for (uint k = 0u; k < 4u; ++k) {
    uint i = first + k;
    if (i >= u_n) break;
    uint f = vis[i] != 0u ? 1u : 0u;
    if (f == 0u) {
      vec3 c = (u_view * vec4(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u], 1.0)).xyz;
      float z = -c.z;
      if (z > u_near) {
        vec2 ndc = u_focal * c.xy / z;
        if (abs(ndc.x) < 1.0 && abs(ndc.y) < 1.0) {
          ivec2 px = clamp(ivec2((ndc * 0.5 + 0.5) * vec2(u_size)), ivec2(0), u_size - 1);
          float zs = imageLoad(u_depth, px).x;
          float h = hsup[i];
          if (zs <= 0.0 || z <= zs + h * (u_radius_mul + u_band_mul) + u_band_m) f = 1u;
        }
      }
    }
    bits |= f << (8u * k);
  }
  flags[w] = bits;
}
)";

}  // namespace

ScreenSpaceParams read_screen_space_params(const sph::Params& p, sph::Backend b) {
  ScreenSpaceParams s;
  const bool has_w = p.has("width"), has_h = p.has("height");
  if (has_w != has_h)
    p.fail(has_w ? "height" : "width", "width and height of the detector image go together: give both, or "
                                       "neither and use 'scale' (a fraction of the camera image size)");
  if (has_w) {
    s.width = int(p.get_int_in("width", std::nullopt, 1, 16384));
    s.height = int(p.get_int_in("height", std::nullopt, 1, 16384));
    if (p.has("scale")) p.fail("scale", "give either width and height or scale, not both");
  } else {
    s.scale = p.get_double_in("scale", 1.0, 0.0, 4.0, true, false);
  }
  if (p.has("band") && p.has("band_m"))
    p.fail("band_m", "give the depth band either in particle radii ('band') or in metres ('band_m'), not both");
  s.band_radii = p.get_double_in("band", 0.0, 0.0, 1000.0);
  s.band_m = p.get_double_in("band_m", 0.0, 0.0, 1000.0);
  s.interval = p.get_int_in("interval", 1, 1, 1000000);
  s.radius_scale = p.get_double_in("radius_scale", 1.5, 0.0, 8.0, true, false);
  s.near_m = p.has("near") ? p.get_double_in("near", std::nullopt, 0.0, 1e6, true, false) : 0.0;
  s.transfer = p.get_enum("transfer", {"auto", "interop", "host"}, std::string("auto"));
  if (s.transfer == "interop" && b != sph::Backend::Cuda)
    p.fail("transfer", "\"interop\" needs the cuda backend; on the cpu backend buffers are uploaded from the host "
                       "(use \"auto\" or \"host\")");
  return s;
}

struct ScreenSpaceDetector::Gl {
  std::shared_ptr<EglContext> ctx;
  Program id_prog, vis_prog, flags_prog;
  VertexArray vao;
  Buffer pos, hsup, vis, flags;
  size_t cap = 0;  // particles the buffers hold
  Texture ids, depth, zbuf;
  Framebuffer fbo;
  int w = 0, h = 0;
#if defined(SPINDRIFT_HAVE_CUDA)
  void* r_pos = nullptr;
  void* r_h = nullptr;
  void* r_flags = nullptr;
#endif
  std::vector<uint8_t> staging;  // host path on the CUDA backend

  void release_interop() {
#if defined(SPINDRIFT_HAVE_CUDA)
    cuda_gl::unregister_buffer(r_pos);
    cuda_gl::unregister_buffer(r_h);
    cuda_gl::unregister_buffer(r_flags);
    r_pos = r_h = r_flags = nullptr;
#endif
  }
};

ScreenSpaceDetector::ScreenSpaceDetector(const sph::Params& p, sph::Backend b)
    : m_params(read_screen_space_params(p, b)), m_backend(b), m_gl(std::make_unique<Gl>()) {
  m_interop = b == sph::Backend::Cuda && m_params.transfer != "host";
  try {
    m_gl->ctx = EglContext::shared();
  } catch (const RenderError& e) {
    throw RenderError(fmt::format("surface detector 'screen_space' ({}): {}", p.path().empty() ? "strategies.surface" : p.path(), e.what()));
  }
  m_gl->ctx->make_current();
  m_gl->id_prog = Program("screen_space id pass", kSphereVS, sphere_fragment_shader(kIdFS).c_str());
  m_gl->vis_prog = Program("screen_space visible pass", kVisibleCS);
  m_gl->flags_prog = Program("screen_space flags pass", kFlagsCS);
  GLuint vao = 0;
  glCreateVertexArrays(1, &vao);
  m_gl->vao = VertexArray(vao);
  check_gl("screen_space: set-up");
}

ScreenSpaceDetector::~ScreenSpaceDetector() {
  if (m_gl && m_gl->ctx) {
    try {
      m_gl->ctx->make_current();
    } catch (...) {
    }
    m_gl->release_interop();
  }
}

std::string ScreenSpaceDetector::gl_description() const { return m_gl->ctx->description(); }

std::vector<uint32_t> ScreenSpaceDetector::id_image() const {
  std::vector<uint32_t> out(size_t(m_w) * size_t(m_h));
  if (out.empty()) return out;
  m_gl->ctx->make_current();
  reset_pixel_store();
  glGetTextureImage(m_gl->ids.id(), 0, GL_RED_INTEGER, GL_UNSIGNED_INT, GLsizei(out.size() * 4), out.data());
  check_gl("screen_space: reading the ID image");
  return out;
}

void ScreenSpaceDetector::detect(const sph::StrategyContext& ctx) {
  const int64_t call = m_calls++;
  if (call % m_params.interval != 0) return;  // flags of the last render stay (and move with the sort)
  Gl& g = *m_gl;
  g.ctx->make_current();
  const bool cuda = m_backend == sph::Backend::Cuda;

  // live count
  int n = 0;
  if (cuda) {
#if defined(SPINDRIFT_HAVE_CUDA)
    cuda_gl::copy_to_host(&n, ctx.live, sizeof(int), "live particle count");
#endif
  } else {
    n = *ctx.live;
  }
  ++m_renders;
  if (n <= 0) return;

  // image size
  const sph::CameraState& cam = ctx.camera;
  const CameraFrame cf = camera_frame(cam);
  int w = m_params.width, h = m_params.height;
  if (w == 0) {
    w = std::max(1, int(std::lround(m_params.scale * cam.width)));
    h = std::max(1, int(std::lround(m_params.scale * cam.height)));
  }
  if (w != g.w || h != g.h) {
    g.ids = make_texture(GL_R32UI, w, h);
    g.depth = make_texture(GL_R32F, w, h);
    g.zbuf = make_texture(GL_DEPTH_COMPONENT32F, w, h);
    GLuint cols[2] = {g.ids.id(), g.depth.id()};
    g.fbo = make_framebuffer("screen_space ID buffer", cols, 2, g.zbuf.id());
    g.w = w;
    g.h = h;
  }
  m_w = w;
  m_h = h;

  // buffers at the world's capacity (grow-only)
  const size_t need = std::max<size_t>(size_t(n), size_t(std::max<int64_t>(ctx.capacity, n)));
  if (need > g.cap) {
    g.release_interop();
    g.pos = make_buffer(12 * need);
    g.hsup = make_buffer(4 * need);
    g.vis = make_buffer(4 * need);
    g.flags = make_buffer(4 * ((need + 3) / 4));
    g.cap = need;
    glVertexArrayVertexBuffer(g.vao.id(), 0, g.pos.id(), 0, 12);
    glVertexArrayAttribFormat(g.vao.id(), 0, 3, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(g.vao.id(), 0, 0);
    glEnableVertexArrayAttrib(g.vao.id(), 0);
    glVertexArrayBindingDivisor(g.vao.id(), 0, 1);
    glVertexArrayVertexBuffer(g.vao.id(), 1, g.hsup.id(), 0, 4);
    glVertexArrayAttribFormat(g.vao.id(), 1, 1, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(g.vao.id(), 1, 1);
    glEnableVertexArrayAttrib(g.vao.id(), 1);
    glVertexArrayBindingDivisor(g.vao.id(), 1, 1);
    check_gl("screen_space: buffer set-up");
#if defined(SPINDRIFT_HAVE_CUDA)
    if (m_interop) {
      glFinish();
      try {
        g.r_pos = cuda_gl::register_buffer(g.pos.id(), cuda_gl::Use::GlReads, "screen_space positions");
        g.r_h = cuda_gl::register_buffer(g.hsup.id(), cuda_gl::Use::GlReads, "screen_space support radii");
        g.r_flags = cuda_gl::register_buffer(g.flags.id(), cuda_gl::Use::GlWrites, "screen_space flags");
      } catch (const RenderError& e) {
        g.release_interop();
        if (m_params.transfer == "interop") throw;
        // "auto": the GL context is not on this CUDA device; copy through the host.
        std::fprintf(stderr, "warning: %s\nwarning: screen_space copies through host memory instead (GL: %s)\n",
                     e.what(), g.ctx->description().c_str());
        m_interop = false;
      }
    }
#endif
  }

  // upload
  // Host uploads are checked on the GPU side (upload_checked): on NVIDIA a lost position
  // upload put every particle at the origin and flagged them all.
  if (!cuda) {
    upload_checked(g.pos.id(), 12 * size_t(n), ctx.P.pos, "screen_space positions");
    upload_checked(g.hsup.id(), 4 * size_t(n), ctx.P.h, "screen_space support radii");
  } else {
#if defined(SPINDRIFT_HAVE_CUDA)
    if (m_interop) {
      cuda_gl::copy_device_to_gl(g.r_pos, ctx.P.pos, 12 * size_t(n), "screen_space positions");
      cuda_gl::copy_device_to_gl(g.r_h, ctx.P.h, 4 * size_t(n), "screen_space support radii");
    } else {
      g.staging.resize(12 * size_t(n));
      cuda_gl::copy_to_host(g.staging.data(), ctx.P.pos, 12 * size_t(n), "screen_space positions");
      upload_checked(g.pos.id(), 12 * size_t(n), g.staging.data(), "screen_space positions");
      cuda_gl::copy_to_host(g.staging.data(), ctx.P.h, 4 * size_t(n), "screen_space support radii");
      upload_checked(g.hsup.id(), 4 * size_t(n), g.staging.data(), "screen_space support radii");
    }
#endif
  }
  check_gl("screen_space: upload");

  // uniforms: r_i = h_i / (2 h_ratio), impostor R_i = radius_scale r_i
  const double h_ratio = ctx.scene ? ctx.scene->h_ratio : 2.0;
  const float r_per_h = float(1.0 / (2.0 * h_ratio));
  const float radius_mul = float(m_params.radius_scale) * r_per_h;
  const float band_mul = float(m_params.band_radii) * r_per_h;
  const double dist = std::sqrt((cam.eye[0] - cam.target[0]) * (cam.eye[0] - cam.target[0]) +
                                (cam.eye[1] - cam.target[1]) * (cam.eye[1] - cam.target[1]) +
                                (cam.eye[2] - cam.target[2]) * (cam.eye[2] - cam.target[2]));
  const float near = float(m_params.near_m > 0 ? m_params.near_m : 1e-3 * dist);
  const auto view = cf.view_matrix();

  // ID pass
  require_complete(g.fbo.id(), "screen_space ID buffer");
  glBindFramebuffer(GL_FRAMEBUFFER, g.fbo.id());
  glViewport(0, 0, w, h);
  glDisable(GL_SCISSOR_TEST);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  const GLuint zero_u[4] = {0, 0, 0, 0};
  const GLfloat zero_f[4] = {0.f, 0.f, 0.f, 0.f};
  glClearBufferuiv(GL_COLOR, 0, zero_u);
  glClearBufferfv(GL_COLOR, 1, zero_f);
  glDepthMask(GL_TRUE);
  glClearBufferfv(GL_DEPTH, 0, zero_f);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_GREATER);
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  glDepthRange(0.0, 1.0);
  // a_level (location 2) has no array here: give it a defined integer current value
  glVertexAttribI4i(2, 0, 0, 0, 0);
  const Program& ip = g.id_prog;
  ip.set_mat4("u_view", view.data());
  ip.set("u_focal", float(cf.focal_x), float(cf.focal_y));
  ip.set("u_radius_mul", radius_mul);
  ip.set("u_near", near);
  ip.use();
  glBindVertexArray(g.vao.id());
  glDrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, n);
  glBindVertexArray(0);
  glDisable(GL_DEPTH_TEST);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  check_gl("screen_space: ID pass");

  // visible pass
  glClearNamedBufferSubData(g.vis.id(), GL_R32UI, 0, GLsizeiptr(4) * n, GL_RED_INTEGER, GL_UNSIGNED_INT, zero_u);
  glBindImageTexture(0, g.ids.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32UI);
  glBindImageTexture(1, g.depth.id(), 0, GL_FALSE, 0, GL_READ_ONLY, GL_R32F);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, g.pos.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, g.hsup.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, g.vis.id());
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, g.flags.id());
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_BUFFER_UPDATE_BARRIER_BIT);
  g.vis_prog.set_ivec2("u_size", w, h);
  g.vis_prog.use();
  glDispatchCompute(GLuint((w + 15) / 16), GLuint((h + 15) / 16), 1);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);

  // flags pass
  const Program& fp = g.flags_prog;
  fp.set_mat4("u_view", view.data());
  fp.set("u_focal", float(cf.focal_x), float(cf.focal_y));
  fp.set_ivec2("u_size", w, h);
  fp.set("u_n", unsigned(n));
  fp.set("u_radius_mul", radius_mul);
  fp.set("u_band_mul", band_mul);
  fp.set("u_band_m", float(m_params.band_m));
  fp.set("u_near", near);
  fp.use();
  const unsigned words = unsigned((n + 3) / 4);
  glDispatchCompute((words + 127) / 128, 1, 1);
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT | GL_SHADER_STORAGE_BARRIER_BIT | GL_CLIENT_MAPPED_BUFFER_BARRIER_BIT);
  glUseProgram(0);
  check_gl("screen_space: flag passes");

  // flags back into P.surface
  if (!cuda) {
    reset_pixel_store();
    glGetNamedBufferSubData(g.flags.id(), 0, GLsizeiptr(n), ctx.P.surface);
  } else {
#if defined(SPINDRIFT_HAVE_CUDA)
    if (m_interop) {
      cuda_gl::copy_gl_to_device(g.r_flags, ctx.P.surface, size_t(n), "screen_space flags");
    } else {
      g.staging.resize(size_t(n));
      glGetNamedBufferSubData(g.flags.id(), 0, GLsizeiptr(n), g.staging.data());
      cuda_gl::copy_to_device(ctx.P.surface, g.staging.data(), size_t(n), "screen_space flags");
    }
#endif
  }
  check_gl("screen_space: read-back");
}

void register_render_strategies(sph::StrategyRegistry& r) {
  using sph::Backend;
  using sph::StrategyKind;
  if (!r.has(StrategyKind::Surface, ScreenSpaceDetector::kId, Backend::Cpu))
    r.add_surface(ScreenSpaceDetector::kId, Backend::Cpu,
                  [](const sph::Params& p) { return std::make_unique<ScreenSpaceDetector>(p, Backend::Cpu); });
#if defined(SPINDRIFT_HAVE_CUDA)
  if (!r.has(StrategyKind::Surface, ScreenSpaceDetector::kId, Backend::Cuda))
    r.add_surface(ScreenSpaceDetector::kId, Backend::Cuda,
                  [](const sph::Params& p) { return std::make_unique<ScreenSpaceDetector>(p, Backend::Cuda); });
#endif
}

}  // namespace render
