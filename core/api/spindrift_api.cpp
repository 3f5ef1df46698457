// The C API (core/api/spindrift.h) over sph::World. Every entry point runs its body in
// guarded(), which turns every C++ exception into a status and the thread's last-error
// message, so nothing is thrown across the C boundary.
#include "core/api/spindrift.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/config/scene.h"
#include "core/exec/backend.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "plugins/host/plugin_loader.h"
#include "strategies/builtin.h"

#ifndef SPINDRIFT_VERSION
#define SPINDRIFT_VERSION "0.0.0"
#endif

namespace {

thread_local std::string t_last_error;
std::mutex g_create_mutex;  // creation, destruction, plugin loading

// Raised for argument errors (null pointers, bad enums): SPD_ERR_INVALID_ARGUMENT.
struct ArgumentError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct StatusError : std::runtime_error {  // any other explicit status
  spd_status status;
  StatusError(spd_status s, const std::string& m) : std::runtime_error(m), status(s) {}
};

}  // namespace

// GL entry points resolved at run time (the library does not link OpenGL).
struct GlFns {
  using BindBuffer = void (*)(unsigned, unsigned);
  using BufferData = void (*)(unsigned, ptrdiff_t, const void*, unsigned);
  using GetIntegerv = void (*)(unsigned, int*);
  using GetError = unsigned (*)();
  BindBuffer bind = nullptr;
  BufferData data = nullptr;
  GetIntegerv get_integerv = nullptr;
  GetError get_error = nullptr;  // optional
  uint32_t buffer = 0;
  int64_t vertices = 0;
  std::vector<float> staging;
};

struct spd_world {
  std::unique_ptr<sph::World> world;
  sph::SceneConfig scene;  // the tree as read plus set_param changes (the world keeps a copy)
  spd_log_fn log = nullptr;
  void* log_user = nullptr;
  double accumulator = 0.0;
  double max_frame_time = 0.25;
  GlFns gl;

  void emit(spd_log_level lv, const std::string& msg) const {
    if (log) log(log_user, lv, msg.c_str());
  }
};

namespace {

spd_status fail(spd_status s, const std::string& msg, const spd_world* w) {
  t_last_error = msg;
  if (w) w->emit(SPD_LOG_ERROR, msg);
  return s;
}

template <class F>
spd_status guarded(const spd_world* w, F&& f) noexcept {
  try {
    f();
    return SPD_OK;
  } catch (const ArgumentError& e) {
    return fail(SPD_ERR_INVALID_ARGUMENT, e.what(), w);
  } catch (const StatusError& e) {
    return fail(e.status, e.what(), w);
  } catch (const sph::ConfigError& e) {
    return fail(SPD_ERR_CONFIG, e.what(), w);
  } catch (const sph::SimulationError& e) {
    return fail(SPD_ERR_SIMULATION, e.what(), w);
  } catch (const sph::DeviceError& e) {
    return fail(SPD_ERR_DEVICE, e.what(), w);
  } catch (const std::bad_alloc&) {
    return fail(SPD_ERR_DEVICE, "out of host memory", w);
  } catch (const std::exception& e) {
    return fail(SPD_ERR_INTERNAL, std::string("internal error: ") + e.what(), w);
  } catch (...) {
    return fail(SPD_ERR_INTERNAL, "internal error: unknown exception", w);
  }
}

void need(const void* p, const char* fn, const char* what) {
  if (!p) throw ArgumentError(std::string(fn) + ": " + what + " is NULL");
}

spd_create_options options_or_default(const spd_create_options* o) {
  spd_create_options d;
  spd_create_options_init(&d);
  if (!o) return d;
  if (o->struct_size == 0) {
    // "0 = the defaults" holds for an all-zero struct; one with fields set but no size
    // would lose them silently (a host that forgot spd_create_options_init).
    int backend = 0;
    std::memcpy(&backend, &o->backend, sizeof backend);
    if (backend != 0 || o->log || o->log_user || o->plugin_paths || o->num_plugin_paths || o->max_frame_time != 0)
      throw ArgumentError("spd_create_options.struct_size is 0 but other fields are set, so they would be ignored; "
                          "call spd_create_options_init() first (or set struct_size = sizeof(spd_create_options))");
    return d;
  }
  if (o->struct_size < sizeof(spd_create_options))
    throw ArgumentError("spd_create_options.struct_size is " + std::to_string(o->struct_size) + ", expected " +
                        std::to_string(sizeof(spd_create_options)) + "; call spd_create_options_init()");
  spd_create_options r = *o;
  if (r.max_frame_time <= 0) r.max_frame_time = d.max_frame_time;
  return r;
}

// The field is read as an int: a host may store any integer there, and loading an
// out-of-range value as the enum type is undefined behaviour in C++ (UBSan: -fsanitize=enum).
sph::Backend backend_of(const spd_backend& field) {
  static_assert(sizeof(spd_backend) == sizeof(int), "spd_backend is an int-sized C enum");
  int b = 0;
  std::memcpy(&b, &field, sizeof b);
  switch (b) {
    case SPD_BACKEND_AUTO: return sph::resolve_backend("auto");
    case SPD_BACKEND_CPU: return sph::Backend::Cpu;
    case SPD_BACKEND_CUDA:
      if (!sph::cuda_compiled())
        throw StatusError(SPD_ERR_UNSUPPORTED, "spd_create_options.backend = SPD_BACKEND_CUDA: this libspindrift "
                                               "was built without the CUDA backend; use SPD_BACKEND_CPU");
      if (!sph::cuda_available())
        throw StatusError(SPD_ERR_DEVICE, "spd_create_options.backend = SPD_BACKEND_CUDA: no usable CUDA device "
                                          "found; use SPD_BACKEND_CPU or SPD_BACKEND_AUTO");
      return sph::Backend::Cuda;
  }
  throw ArgumentError("spd_create_options.backend: " + std::to_string(int(b)) +
                      " is not SPD_BACKEND_AUTO, SPD_BACKEND_CPU or SPD_BACKEND_CUDA");
}

spd_status create_world(const spd_create_options* opt_in, spd_world** out,
                        const std::function<sph::SceneConfig()>& load) {
  if (out) *out = nullptr;
  return guarded(nullptr, [&] {
    need(out, "spd_world_create", "out");
    spd_create_options opt = options_or_default(opt_in);
    auto w = std::make_unique<spd_world>();
    w->log = opt.log;
    w->log_user = opt.log_user;
    w->max_frame_time = opt.max_frame_time;
    std::vector<std::string> paths;
    if (opt.num_plugin_paths < 0) throw ArgumentError("spd_create_options.num_plugin_paths is negative");
    if (opt.num_plugin_paths > 0) need(opt.plugin_paths, "spd_world_create", "options->plugin_paths");
    for (int i = 0; i < opt.num_plugin_paths; ++i) {
      need(opt.plugin_paths[i], "spd_world_create", "an entry of options->plugin_paths");
      paths.emplace_back(opt.plugin_paths[i]);
    }
    std::lock_guard<std::mutex> lock(g_create_mutex);
    sph::register_builtin_strategies(sph::StrategyRegistry::global());
    try {
      w->scene = load();
      for (const auto& p : sph::load_plugins_for_scene(w->scene, paths)) {
        std::string s;
        for (const auto& id : p.strategies) s += (s.empty() ? "" : ", ") + id;
        w->emit(SPD_LOG_INFO, "plugin " + p.name + " " + p.version + " (" + p.path + "): " + s);
      }
      sph::Backend b = backend_of(opt.backend);
      w->world = sph::World::create(w->scene, b);
      w->scene.root.finish();  // unknown keys fail; the strategies have read theirs
    } catch (...) {
      // Log through the host's callback too, which is known only now.
      try {
        throw;
      } catch (const std::exception& e) {
        w->emit(SPD_LOG_ERROR, e.what());
        throw;
      }
    }
    const auto& s = w->world->scene();
    char buf[256];
    std::snprintf(buf, sizeof(buf), "world '%s' on %s: %lld particles, dt %.4g s, adaptivity %s",
                  s.name.c_str(), sph::backend_name(w->world->backend()), (long long)w->world->stats().count, s.dt,
                  s.adaptivity.enabled ? "on" : "off");
    w->emit(SPD_LOG_INFO, buf);
    *out = w.release();
  });
}

spd_world& world_of(spd_world* w, const char* fn) {
  if (!w) throw ArgumentError(std::string(fn) + ": the world handle is NULL");
  if (!w->world) throw ArgumentError(std::string(fn) + ": the world handle is not a live world");
  return *w;
}

// --- parameters ---------------------------------------------------------------------

std::shared_ptr<sph::ParamNode> clone(const sph::ParamNode& n) {
  auto c = std::make_shared<sph::ParamNode>();
  c->loc = n.loc;
  c->used = n.used;
  if (auto* t = std::get_if<sph::ParamTable>(&n.value)) {
    sph::ParamTable tt;
    for (const auto& [k, v] : *t) tt[k] = clone(*v);
    c->value = tt;
  } else if (auto* a = std::get_if<sph::ParamArray>(&n.value)) {
    sph::ParamArray aa;
    for (const auto& v : *a) aa.push_back(clone(*v));
    c->value = aa;
  } else {
    c->value = n.value;
  }
  return c;
}

std::string fmt_double(double v) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.15g", v);  // shortest of 15/17 digits that reads back exactly
  if (std::strtod(b, nullptr) != v) std::snprintf(b, sizeof(b), "%.17g", v);
  std::string s = b;
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // stays a TOML float
  return s;
}
std::string fmt_vec(const sph::Vec3d& v) {
  std::string s = "[";  // appended, not "[" + string&&: GCC 12 warns falsely (-Wrestrict) on that
  for (int a = 0; a < 3; ++a) (s += a ? ", " : "") += fmt_double(v[a]);
  return s += "]";
}
std::string fmt_string(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') o += '\\';
    o += ch;
  }
  return o + "\"";
}

std::string fmt_node(const sph::ParamNode& n) {
  struct V {
    std::string operator()(std::monostate) const { return "\"\""; }
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return fmt_double(d); }
    std::string operator()(const std::string& s) const { return fmt_string(s); }
    std::string operator()(const sph::ParamArray& a) const {
      std::string s = "[";
      for (size_t i = 0; i < a.size(); ++i) s += (i ? ", " : "") + fmt_node(*a[i]);
      return s + "]";
    }
    std::string operator()(const sph::ParamTable& t) const {
      std::string s = "{";
      bool first = true;
      for (const auto& [k, v] : t) {
        s += (first ? " " : ", ") + k + " = " + fmt_node(*v);
        first = false;
      }
      return s + (first ? "}" : " }");
    }
  };
  return std::visit(V{}, n.value);
}

// Effective values: what the engine uses, also when the scene leaves the key out.
const std::map<std::string, std::function<std::string(const sph::SceneConfig&)>>& effective_keys() {
  using S = const sph::SceneConfig&;
  static const std::map<std::string, std::function<std::string(S)>> m = {
      {"scene.name", [](S s) { return fmt_string(s.name); }},
      {"domain.min", [](S s) { return fmt_vec(s.domain_min); }},
      {"domain.max", [](S s) { return fmt_vec(s.domain_max); }},
      {"domain.open_top", [](S s) { return std::string(s.open_top ? "true" : "false"); }},
      {"resolution.spacing", [](S s) { return fmt_double(s.spacing); }},
      {"resolution.h_ratio", [](S s) { return fmt_double(s.h_ratio); }},
      {"physics.rho0", [](S s) { return fmt_double(s.rho0); }},
      {"physics.gamma", [](S s) { return fmt_double(s.gamma); }},
      {"physics.B", [](S s) { return fmt_double(s.B); }},
      {"physics.sound_speed", [](S s) { return fmt_double(s.sound_speed); }},
      {"physics.viscosity", [](S s) { return fmt_double(s.viscosity); }},
      {"physics.artificial_viscosity", [](S s) { return fmt_double(s.artificial_viscosity); }},
      {"physics.cohesion", [](S s) { return fmt_double(s.cohesion); }},
      {"physics.gravity", [](S s) { return fmt_vec(s.gravity); }},
      {"time.dt", [](S s) { return fmt_double(s.dt); }},
      {"time.end", [](S s) { return fmt_double(s.end_time); }},
      {"time.frame_rate", [](S s) { return fmt_double(s.frame_rate); }},
      {"time.cfl_number", [](S s) { return fmt_double(s.cfl_number); }},
      {"time.velocity_limit_alpha", [](S s) { return fmt_double(s.velocity_limit_alpha); }},
      {"adaptivity.enabled", [](S s) { return std::string(s.adaptivity.enabled ? "true" : "false"); }},
      {"adaptivity.merge", [](S s) { return std::string(s.adaptivity.merge ? "true" : "false"); }},
      {"adaptivity.delta_lambda", [](S s) { return fmt_double(s.adaptivity.delta_lambda); }},
      {"adaptivity.decide_interval", [](S s) { return std::to_string(s.adaptivity.decide_interval); }},
      {"adaptivity.hysteresis_steps", [](S s) { return std::to_string(s.adaptivity.hysteresis_steps); }},
  };
  return m;
}

const std::vector<std::string>& live_keys() {
  static const std::vector<std::string> k = {"physics.gravity",  "physics.viscosity",          "physics.artificial_viscosity",
                                             "adaptivity.merge", "adaptivity.decide_interval", "time.end"};
  return k;
}

// The node at a dotted key path ("strategies.split.threshold", "fluid[0].velocity").
const sph::ParamNode* find_node(const sph::ParamNode& root, const std::string& path) {
  const sph::ParamNode* n = &root;
  size_t a = 0;
  while (n && a <= path.size()) {
    size_t b = path.find('.', a);
    if (b == std::string::npos) b = path.size();
    std::string part = path.substr(a, b - a);
    long index = -1;
    if (auto lb = part.find('['); lb != std::string::npos && part.back() == ']') {
      index = std::strtol(part.c_str() + lb + 1, nullptr, 10);
      part = part.substr(0, lb);
    }
    auto* t = std::get_if<sph::ParamTable>(&n->value);
    if (!t) return nullptr;
    auto it = t->find(part);
    if (it == t->end()) return nullptr;
    n = it->second.get();
    if (index >= 0) {
      auto* arr = std::get_if<sph::ParamArray>(&n->value);
      if (!arr || index >= long(arr->size())) return nullptr;
      n = (*arr)[index].get();
    }
    a = b + 1;
  }
  return n;
}

std::vector<std::string> all_known_keys(const spd_world& w) {
  std::vector<std::string> k;
  for (const auto& [name, _] : effective_keys()) k.push_back(name);
  (void)w;
  return k;
}

// --- OpenGL ------------------------------------------------------------------------------
constexpr unsigned kGlArrayBuffer = 0x8892, kGlArrayBufferBinding = 0x8894, kGlStreamDraw = 0x88E0;

void gl_fill(spd_world& w) {
  if (!w.gl.buffer) throw StatusError(SPD_ERR_INVALID_ARGUMENT, "spd_world_gl_update: no GL buffer is registered; "
                                                                "call spd_world_gl_register_buffer first");
  sph::FrameSnapshot f = w.world->snapshot();
  const size_t n = f.count();
  w.gl.staging.resize(4 * n);
  for (size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) w.gl.staging[4 * i + a] = f.position[3 * i + a];
    w.gl.staging[4 * i + 3] = float(f.level[i]);
  }
  if (w.gl.get_error) w.gl.get_error();  // clear errors left by the host
  int prev = 0;
  w.gl.get_integerv(kGlArrayBufferBinding, &prev);
  w.gl.bind(kGlArrayBuffer, w.gl.buffer);
  w.gl.data(kGlArrayBuffer, ptrdiff_t(w.gl.staging.size() * sizeof(float)), w.gl.staging.data(), kGlStreamDraw);
  w.gl.bind(kGlArrayBuffer, unsigned(prev));
  if (w.gl.get_error) {
    unsigned e = w.gl.get_error();
    if (e != 0) {
      char b[160];
      std::snprintf(b, sizeof(b), "spd_world_gl_update: OpenGL error 0x%04x while filling buffer %u (is a GL context "
                                  "current, and is the buffer a name it created?)", e, w.gl.buffer);
      throw StatusError(SPD_ERR_DEVICE, b);
    }
  }
  w.gl.vertices = int64_t(n);
}

}  // namespace

extern "C" {

void spd_create_options_init(spd_create_options* o) {
  if (!o) return;
  std::memset(o, 0, sizeof(*o));
  o->struct_size = sizeof(spd_create_options);
  o->backend = SPD_BACKEND_AUTO;
  o->max_frame_time = 0.25;
}

int32_t spd_api_version(void) { return SPD_API_VERSION; }
const char* spd_version_string(void) { return SPINDRIFT_VERSION; }
const char* spd_last_error(void) { return t_last_error.c_str(); }

const char* spd_status_name(spd_status s) {
  switch (s) {
    case SPD_OK: return "SPD_OK";
    case SPD_ERR_INVALID_ARGUMENT: return "SPD_ERR_INVALID_ARGUMENT";
    case SPD_ERR_CONFIG: return "SPD_ERR_CONFIG";
    case SPD_ERR_SIMULATION: return "SPD_ERR_SIMULATION";
    case SPD_ERR_DEVICE: return "SPD_ERR_DEVICE";
    case SPD_ERR_BUFFER_TOO_SMALL: return "SPD_ERR_BUFFER_TOO_SMALL";
    case SPD_ERR_NOT_FOUND: return "SPD_ERR_NOT_FOUND";
    case SPD_ERR_UNSUPPORTED: return "SPD_ERR_UNSUPPORTED";
    case SPD_ERR_INTERNAL: return "SPD_ERR_INTERNAL";
  }
  return "SPD_ERR_UNKNOWN_STATUS";
}

spd_status spd_load_plugin(const char* path) {
  return guarded(nullptr, [&] {
    need(path, "spd_load_plugin", "path");
    std::lock_guard<std::mutex> lock(g_create_mutex);
    sph::load_plugin(path);
  });
}

spd_status spd_world_create_from_string(const char* toml, const char* name, const spd_create_options* options,
                                        spd_world** out) {
  if (!toml) {
    if (out) *out = nullptr;
    return fail(SPD_ERR_INVALID_ARGUMENT, "spd_world_create_from_string: toml is NULL", nullptr);
  }
  std::string text = toml, nm = name && *name ? name : "<string>";
  return create_world(options, out, [&] { return sph::load_scene_from_string(text, nm); });
}

spd_status spd_world_create_from_file(const char* path, const spd_create_options* options, spd_world** out) {
  if (!path) {
    if (out) *out = nullptr;
    return fail(SPD_ERR_INVALID_ARGUMENT, "spd_world_create_from_file: path is NULL", nullptr);
  }
  std::string p = path;
  return create_world(options, out, [&] { return sph::load_scene(p); });
}

void spd_world_destroy(spd_world* w) {
  if (!w) return;
  try {
    std::lock_guard<std::mutex> lock(g_create_mutex);
    delete w;
  } catch (...) {
    // A failing device free during teardown: nothing the host could do.
  }
}

spd_status spd_world_set_param(spd_world* w, const char* key_path, const char* value) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_set_param");
    need(key_path, "spd_world_set_param", "key_path");
    need(value, "spd_world_set_param", "value");
    const std::string key = key_path;
    const auto& live = live_keys();
    if (std::find(live.begin(), live.end(), key) == live.end()) {
      std::string list;
      for (const auto& k : live) list += (list.empty() ? "" : ", ") + k;
      bool known = effective_keys().count(key) || find_node(*W.scene.root.node(), key);
      if (known)
        throw StatusError(SPD_ERR_UNSUPPORTED, "spd_world_set_param: key '" + key +
                                                   "' is read when the world is created and cannot change while it "
                                                   "runs; create a new world with the new value (keys that can "
                                                   "change: " + list + ")");
      std::vector<std::string> cands = live;
      for (const auto& k : all_known_keys(W)) cands.push_back(k);
      std::string near = sph::closest_name(key, cands);
      throw sph::ConfigError("spd_world_set_param: unknown key '" + key + "'" +
                             (near.empty() ? "" : "; did you mean '" + near + "'?") + " (keys that can change: " +
                             list + ")");
    }
    auto root = clone(*W.scene.root.node());
    try {
      sph::apply_override(*root, key + "=" + value);
    } catch (const sph::ConfigError& e) {
      throw sph::ConfigError(std::string("spd_world_set_param('") + key + "', '" + value + "'): " + e.what());
    }
    sph::SceneConfig s;
    try {
      s = sph::scene_from_params(sph::Params(root, "", W.scene.file));
    } catch (const sph::ConfigError& e) {
      throw sph::ConfigError(std::string("spd_world_set_param('") + key + "', '" + value + "'): " + e.what());
    }
    if (s.up_axis != W.world->scene().up_axis)
      throw sph::ConfigError("spd_world_set_param('" + key + "', '" + value +
                             "'): gravity would change the vertical axis (the tank walls and grids are built for "
                             "it); keep the largest component on the same axis or create a new world");
    if (s.end_time < W.world->time())
      throw sph::ConfigError("spd_world_set_param('" + key + "', '" + value + "'): time.end is before the current "
                             "time " + fmt_double(W.world->time()) + " s");
    W.world->apply_live_parameters(s);
    s.root = sph::Params(root, "", W.scene.file);
    W.scene = std::move(s);
    W.emit(SPD_LOG_DEBUG, "set " + key + " = " + value);
  });
}

spd_status spd_world_get_param(spd_world* w, const char* key_path, char* buf, size_t buf_size, size_t* needed) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_get_param");
    need(key_path, "spd_world_get_param", "key_path");
    const std::string key = key_path;
    std::string v;
    auto eff = effective_keys().find(key);
    if (eff != effective_keys().end()) {
      v = eff->second(W.world->scene());
    } else if (const sph::ParamNode* n = find_node(*W.scene.root.node(), key)) {
      v = fmt_node(*n);
    } else {
      std::string near = sph::closest_name(key, all_known_keys(W));
      throw StatusError(SPD_ERR_NOT_FOUND, "spd_world_get_param: key '" + key +
                                               "' is not set in the scene and has no reported default" +
                                               (near.empty() ? "" : "; did you mean '" + near + "'?"));
    }
    if (needed) *needed = v.size() + 1;
    if (!buf && buf_size == 0) {  // a size query (the documented form): not an error, nothing logged
      if (!needed) throw ArgumentError("spd_world_get_param: a size query (buf NULL, buf_size 0) needs `needed`");
      return;
    }
    if (!buf || buf_size < v.size() + 1)
      throw StatusError(SPD_ERR_BUFFER_TOO_SMALL, "spd_world_get_param: '" + key + "' needs a buffer of " +
                                                      std::to_string(v.size() + 1) + " bytes, got " +
                                                      std::to_string(buf ? buf_size : 0));
    std::memcpy(buf, v.c_str(), v.size() + 1);
  });
}

spd_status spd_world_step(spd_world* w) {
  return guarded(w, [&] { world_of(w, "spd_world_step").world->step(); });
}

spd_status spd_world_advance(spd_world* w, double frame_time, int32_t* steps_taken, double* alpha) {
  if (steps_taken) *steps_taken = 0;
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_advance");
    if (!std::isfinite(frame_time) || frame_time < 0)
      throw ArgumentError("spd_world_advance: frame_time " + fmt_double(frame_time) +
                          " must be finite and >= 0 (seconds)");
    if (frame_time > W.max_frame_time) {
      W.emit(SPD_LOG_WARNING, "spd_world_advance: frame time " + fmt_double(frame_time) + " s clamped to " +
                                  fmt_double(W.max_frame_time) + " s (spd_create_options.max_frame_time)");
      frame_time = W.max_frame_time;
    }
    const double dt = W.world->scene().dt;
    W.accumulator += frame_time;
    // Whole steps in the accumulator; the tolerance keeps 3 frames of exactly 3 dt from
    // losing a step to rounding.
    const int64_t n = int64_t(std::floor(W.accumulator / dt + 1e-9));
    for (int64_t i = 0; i < n; ++i) {
      W.world->step();
      if (steps_taken) *steps_taken = int32_t(i + 1);
    }
    W.accumulator -= double(n) * dt;
    if (W.accumulator < 0) W.accumulator = 0;
    if (alpha) *alpha = std::min(W.accumulator / dt, std::nextafter(1.0, 0.0));
  });
}

spd_status spd_world_time(spd_world* w, double* time, int64_t* steps) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_time");
    if (time) *time = W.world->time();
    if (steps) *steps = W.world->steps();
  });
}

spd_status spd_world_stats(spd_world* w, spd_stats* out) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_stats");
    need(out, "spd_world_stats", "out");
    sph::WorldStats s = W.world->stats();
    out->time = W.world->time();
    out->steps = W.world->steps();
    out->particles = s.count;
    out->level0 = s.per_level[0];
    out->level1 = s.per_level[1];
    out->splits = s.splits;
    out->merges = s.merges;
    out->max_density_error = s.max_density_error;
    out->mean_density_error = s.mean_density_error;
    out->avg_neighbors = s.avg_neighbors;
    out->max_speed = s.max_speed;
    out->dt = W.world->scene().dt;
  });
}

spd_status spd_world_set_camera(spd_world* w, const spd_camera* c) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_set_camera");
    need(c, "spd_world_set_camera", "camera");
    sph::CameraState s;
    double fwd[3], len2 = 0, up2 = 0, cr2 = 0;
    for (int a = 0; a < 3; ++a) {
      s.eye[a] = c->eye[a];
      s.target[a] = c->target[a];
      s.up[a] = c->up[a];
      fwd[a] = c->target[a] - c->eye[a];
      len2 += fwd[a] * fwd[a];
      up2 += c->up[a] * c->up[a];
      if (!std::isfinite(c->eye[a]) || !std::isfinite(c->target[a]) || !std::isfinite(c->up[a]))
        throw sph::ConfigError("spd_world_set_camera: eye, target and up must be finite");
    }
    double cr[3] = {fwd[1] * c->up[2] - fwd[2] * c->up[1], fwd[2] * c->up[0] - fwd[0] * c->up[2],
                    fwd[0] * c->up[1] - fwd[1] * c->up[0]};
    for (double v : cr) cr2 += v * v;
    if (len2 == 0) throw sph::ConfigError("spd_world_set_camera: target coincides with eye");
    if (up2 == 0 || cr2 <= 1e-12 * len2 * up2)
      throw sph::ConfigError("spd_world_set_camera: up is zero or parallel to the viewing direction");
    if (!(c->fov_y_deg > 1 && c->fov_y_deg < 179))
      throw sph::ConfigError("spd_world_set_camera: fov_y_deg " + fmt_double(c->fov_y_deg) +
                             " is outside (1, 179) degrees");
    if (c->width < 16 || c->width > 8192 || c->height < 16 || c->height > 8192)
      throw sph::ConfigError("spd_world_set_camera: width and height must be in [16, 8192] pixels (got " +
                             std::to_string(c->width) + " x " + std::to_string(c->height) + ")");
    s.fov_y_deg = c->fov_y_deg;
    s.width = c->width;
    s.height = c->height;
    W.world->set_camera(s);
  });
}

spd_status spd_world_get_camera(spd_world* w, spd_camera* c) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_get_camera");
    need(c, "spd_world_get_camera", "camera");
    sph::CameraState s = W.world->camera();
    for (int a = 0; a < 3; ++a) {
      c->eye[a] = s.eye[a];
      c->target[a] = s.target[a];
      c->up[a] = s.up[a];
    }
    c->fov_y_deg = s.fov_y_deg;
    c->width = s.width;
    c->height = s.height;
  });
}

spd_status spd_world_clear_camera(spd_world* w) {
  return guarded(w, [&] { world_of(w, "spd_world_clear_camera").world->clear_camera(); });
}

spd_status spd_world_particle_count(spd_world* w, int64_t* count) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_particle_count");
    need(count, "spd_world_particle_count", "count");
    *count = int64_t(W.world->snapshot().count());
  });
}

spd_status spd_world_read_particles(spd_world* w, float* position, float* velocity, int8_t* level, int64_t* id,
                                    int64_t capacity, int64_t* count) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_read_particles");
    if (capacity < 0) throw ArgumentError("spd_world_read_particles: capacity is negative");
    sph::FrameSnapshot f = W.world->snapshot();
    const int64_t n = int64_t(f.count());
    if (count) *count = n;
    if (n > capacity)
      throw StatusError(SPD_ERR_BUFFER_TOO_SMALL, "spd_world_read_particles: " + std::to_string(n) +
                                                      " live particles, buffers hold " + std::to_string(capacity) +
                                                      "; query spd_world_particle_count and grow them");
    if (position) std::memcpy(position, f.position.data(), sizeof(float) * 3 * size_t(n));
    if (velocity) std::memcpy(velocity, f.velocity.data(), sizeof(float) * 3 * size_t(n));
    if (level) std::memcpy(level, f.level.data(), size_t(n));
    if (id) std::memcpy(id, f.id.data(), sizeof(int64_t) * size_t(n));
  });
}

spd_status spd_world_device_pointers(spd_world* w, spd_device_pointers* out) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_device_pointers");
    need(out, "spd_world_device_pointers", "out");
    W.world->sync();
    sph::World::DeviceArrays d = W.world->device_arrays();
    out->backend = W.world->backend() == sph::Backend::Cuda ? SPD_BACKEND_CUDA : SPD_BACKEND_CPU;
    out->position = static_cast<const float*>(d.pos);
    out->velocity = static_cast<const float*>(d.vel);
    out->level = d.level;
    out->id = d.id;
    out->state = d.state;
    out->blend = d.blend;
    out->count = d.count;
    out->capacity = d.capacity;
  });
}

spd_status spd_world_gl_register_buffer(spd_world* w, spd_gl_get_proc get_proc, uint32_t buffer) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_gl_register_buffer");
    if (buffer == 0) {
      W.gl = GlFns{};
      return;
    }
    need(reinterpret_cast<const void*>(get_proc), "spd_world_gl_register_buffer", "get_proc");
    GlFns g;
    auto get = [&](const char* name, bool required) {
      void* p = get_proc(name);
      if (!p && required)
        throw StatusError(SPD_ERR_UNSUPPORTED, std::string("spd_world_gl_register_buffer: get_proc(\"") + name +
                                                   "\") returned NULL; an OpenGL 1.5+ context must be current");
      return p;
    };
    g.bind = reinterpret_cast<GlFns::BindBuffer>(get("glBindBuffer", true));
    g.data = reinterpret_cast<GlFns::BufferData>(get("glBufferData", true));
    g.get_integerv = reinterpret_cast<GlFns::GetIntegerv>(get("glGetIntegerv", true));
    g.get_error = reinterpret_cast<GlFns::GetError>(get("glGetError", false));
    g.buffer = buffer;
    W.gl = std::move(g);
    gl_fill(W);  // the buffer holds the current particles from the start
  });
}

spd_status spd_world_gl_update(spd_world* w) {
  return guarded(w, [&] { gl_fill(world_of(w, "spd_world_gl_update")); });
}

spd_status spd_world_gl_vertex_count(spd_world* w, int64_t* count) {
  return guarded(w, [&] {
    spd_world& W = world_of(w, "spd_world_gl_vertex_count");
    need(count, "spd_world_gl_vertex_count", "count");
    *count = W.gl.vertices;
  });
}

}  // extern "C"
