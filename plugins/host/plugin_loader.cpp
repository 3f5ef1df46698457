#include "plugins/host/plugin_loader.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <tuple>

#include "core/base/error.h"
#include "plugins/sdk/spindrift_plugin.h"
#include "strategies/builtin.h"

namespace sph {

namespace fs = std::filesystem;

namespace {

std::mutex g_mutex;

struct RegistryState {
  std::vector<LoadedPlugin> loaded;
  std::map<std::tuple<StrategyKind, std::string, Backend>, std::string> owner;  // -> plugin file
};
std::map<const StrategyRegistry*, RegistryState>& states() {
  static std::map<const StrategyRegistry*, RegistryState> s;
  return s;
}
// The state of `reg`. A registry that lacks what its state says was registered is a new
// registry at the address of a destroyed one: its state starts afresh.
RegistryState& state_of(const StrategyRegistry& reg) {
  RegistryState& st = states()[&reg];
  for (const auto& [key, file] : st.owner)
    if (!reg.has(std::get<0>(key), std::get<1>(key), std::get<2>(key))) {
      st = RegistryState{};
      break;
    }
  return st;
}

// Collects what the entry point registers; nothing reaches the registry until the whole
// plugin has been checked.
struct StagingRegistrar final : PluginRegistrar {
  struct Entry {
    StrategyKind kind;
    std::string id;
    Backend backend;
    Factory<SurfaceDetector> surface;
    Factory<SplitCriterion> split;
    Factory<BlendingScheme> blending;
  };
  std::vector<Entry> entries;
  void add_surface(const char* id, Backend b, Factory<SurfaceDetector> f) override {
    entries.push_back({StrategyKind::Surface, id ? id : "", b, std::move(f), {}, {}});
  }
  void add_split(const char* id, Backend b, Factory<SplitCriterion> f) override {
    entries.push_back({StrategyKind::Split, id ? id : "", b, {}, std::move(f), {}});
  }
  void add_blending(const char* id, Backend b, Factory<BlendingScheme> f) override {
    entries.push_back({StrategyKind::Blending, id ? id : "", b, {}, {}, std::move(f)});
  }
};

std::string hex(uint64_t v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%016llx", (unsigned long long)v);
  return b;
}

// libspindrift.so may have been dlopened RTLD_LOCAL by a game engine; plugins resolve
// the engine's symbols from the global scope, so make the library that contains this
// loader global first. For an executable this is a harmless no-op.
void promote_host_to_global() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&promote_host_to_global), &info) && info.dli_fname) {
    void* h = dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
    (void)h;  // kept open: the host library stays loaded as long as the process runs
  }
}

bool looks_like_path(const std::string& e) {
  return e.find('/') != std::string::npos || (e.size() > 3 && e.compare(e.size() - 3, 3, ".so") == 0);
}

}  // namespace

LoadedPlugin load_plugin(const std::string& path_in, StrategyRegistry& reg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::error_code ec;
  if (!fs::exists(path_in, ec))
    throw ConfigError("plugin '" + path_in + "': file not found (give the path to the plugin's .so, or put its "
                      "directory on --plugin-path / SPINDRIFT_PLUGIN_PATH)");
  if (fs::is_directory(path_in, ec))
    throw ConfigError("plugin '" + path_in + "' is a directory, not a plugin file");
  std::string path = fs::canonical(path_in, ec).string();
  if (ec || path.empty()) path = fs::absolute(path_in, ec).string();  // never dlopen("") (the program itself)
  if (path.empty()) path = path_in;
  RegistryState& st = state_of(reg);
  for (const auto& p : st.loaded)
    if (p.path == path) return p;  // already loaded into this registry

  register_builtin_strategies(reg);  // so that a clash with a built-in id is seen
  promote_host_to_global();
  dlerror();
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle)
    throw ConfigError("plugin '" + path + "': cannot be loaded: " + std::string(dlerror()) +
                      " (an undefined sph:: symbol means it was built against another Spindrift version, or the "
                      "host does not export the engine: link executables with ENABLE_EXPORTS or use libspindrift)");
  dlerror();
  auto entry = reinterpret_cast<SpindriftPluginEntry>(dlsym(handle, SPINDRIFT_PLUGIN_ENTRY_NAME));
  if (!entry) {
    dlclose(handle);
    throw ConfigError("plugin '" + path + "': no entry point '" SPINDRIFT_PLUGIN_ENTRY_NAME
                      "' (not a Spindrift plugin; define it with SPINDRIFT_PLUGIN(name, version, "
                      "register_fn) from plugins/sdk/spindrift_plugin.h)");
  }
  StagingRegistrar staging;
  SpindriftPluginHost host{SPINDRIFT_PLUGIN_ABI_VERSION, uint32_t(sizeof(SpindriftPluginHost)),
                           plugin_layout_hash(), &staging, path.c_str()};
  SpindriftPluginInfo info{};
  int rc = entry(&host, &info);
  // The host checks too: a hand-written entry point may not.
  if (rc == SPINDRIFT_PLUGIN_ABI_MISMATCH || info.abi_version != SPINDRIFT_PLUGIN_ABI_VERSION ||
      info.layout_hash != plugin_layout_hash()) {
    // Not dlclosed: a plugin that ran code may have left static state behind.
    std::string what = info.abi_version != SPINDRIFT_PLUGIN_ABI_VERSION
                           ? "plugin ABI version " + std::to_string(info.abi_version) + ", engine ABI version " +
                                 std::to_string(SPINDRIFT_PLUGIN_ABI_VERSION)
                           : "ABI version " + std::to_string(info.abi_version) + " on both sides, but the type " +
                                 "layout differs (plugin " + hex(info.layout_hash) + ", engine " +
                                 hex(plugin_layout_hash()) + ")";
    throw ConfigError("plugin '" + path + "': ABI mismatch: " + what +
                      "; rebuild the plugin against this engine's plugins/sdk headers");
  }
  if (rc != SPINDRIFT_PLUGIN_OK)
    throw ConfigError("plugin '" + path + "': registration failed: " +
                      (info.error[0] ? std::string(info.error) : "entry point returned " + std::to_string(rc)));
  if (staging.entries.empty())
    throw ConfigError("plugin '" + path + "' registers no strategy");
  // Check every id before adding any.
  for (size_t i = 0; i < staging.entries.size(); ++i) {
    const auto& e = staging.entries[i];
    std::string what = std::string(strategy_kind_name(e.kind)) + " strategy '" + e.id + "' (" +
                       backend_name(e.backend) + ")";
    if (e.id.empty()) throw ConfigError("plugin '" + path + "' registers a " + what + " with an empty id");
    bool clash = reg.has(e.kind, e.id, e.backend);
    for (size_t j = 0; j < i && !clash; ++j)
      clash = staging.entries[j].kind == e.kind && staging.entries[j].id == e.id &&
              staging.entries[j].backend == e.backend;
    if (clash) {
      auto it = st.owner.find({e.kind, e.id, e.backend});
      std::string by = it != st.owner.end() ? "plugin '" + it->second + "'"
                                            : "a built-in strategy or the program itself";
      throw ConfigError("plugin '" + path + "': duplicate id: " + what + " is already registered by " + by +
                        "; rename the strategy id in the plugin");
    }
  }
  LoadedPlugin lp;
  lp.path = path;
  lp.name = info.name ? info.name : "";
  lp.version = info.version ? info.version : "";
  for (auto& e : staging.entries) {
    if (e.kind == StrategyKind::Surface) reg.add_surface(e.id, e.backend, std::move(e.surface));
    if (e.kind == StrategyKind::Split) reg.add_split(e.id, e.backend, std::move(e.split));
    if (e.kind == StrategyKind::Blending) reg.add_blending(e.id, e.backend, std::move(e.blending));
    st.owner[{e.kind, e.id, e.backend}] = path;
    lp.strategies.push_back(std::string(strategy_kind_name(e.kind)) + " " + e.id + " (" + backend_name(e.backend) +
                            ")");
  }
  st.loaded.push_back(lp);
  return lp;
}

std::vector<std::string> plugin_path_from_env() {
  std::vector<std::string> out;
  const char* env = std::getenv("SPINDRIFT_PLUGIN_PATH");
  if (!env) return out;
  std::string s = env;
  size_t a = 0;
  while (a <= s.size()) {
    size_t b = s.find(':', a);
    if (b == std::string::npos) b = s.size();
    if (b > a) out.push_back(s.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

std::string resolve_plugin(const std::string& entry, const std::string& base_dir,
                           const std::vector<std::string>& search_dirs) {
  std::error_code ec;
  std::vector<std::string> tried;
  if (looks_like_path(entry)) {
    fs::path p(entry);
    if (p.is_relative() && !base_dir.empty()) p = fs::path(base_dir) / p;
    if (fs::is_regular_file(p, ec)) return p.string();
    throw ConfigError("plugin '" + entry + "': file not found (looked for " + p.string() +
                      "; a relative path is taken from the scene file's directory)");
  }
  for (const auto& d : search_dirs) {
    for (const std::string& f : {"libspindrift_" + entry + ".so", "lib" + entry + ".so", entry + ".so", entry}) {
      fs::path p = fs::path(d) / f;
      if (fs::is_regular_file(p, ec)) return p.string();
      tried.push_back(p.string());
    }
  }
  std::string list;
  for (const auto& d : search_dirs) list += (list.empty() ? "" : ", ") + d;
  throw ConfigError("plugin '" + entry + "': not found in the plugin search path (" +
                    (list.empty() ? std::string("empty") : list) +
                    "); add its directory with --plugin-path DIR or SPINDRIFT_PLUGIN_PATH, or give a path");
}

std::vector<LoadedPlugin> load_plugins_for_scene(const SceneConfig& scene, const std::vector<std::string>& plugin_path,
                                                 StrategyRegistry& reg) {
  std::vector<std::string> entries = plugin_path;
  for (auto& e : plugin_path_from_env()) entries.push_back(e);
  std::vector<std::string> dirs;
  std::vector<LoadedPlugin> out;
  std::error_code ec;
  const size_t explicit_entries = plugin_path.size();
  for (size_t i = 0; i < entries.size(); ++i) {
    const std::string& e = entries[i];
    if (fs::is_directory(e, ec)) dirs.push_back(e);
    else if (fs::exists(e, ec)) out.push_back(load_plugin(e, reg));
    else if (i < explicit_entries)  // SPINDRIFT_PLUGIN_PATH may name absent directories, like PATH
      throw ConfigError("plugin path entry '" + e + "': no such file or directory (fix or drop that --plugin-path, "
                        "or that entry of spd_create_options.plugin_paths)");
  }
  std::string base = scene.file.empty() ? std::string() : fs::path(scene.file).parent_path().string();
  if (!base.empty() && !fs::is_directory(base, ec)) base.clear();  // scene from a string
  for (const auto& e : scene.plugins) {
    try {
      out.push_back(load_plugin(resolve_plugin(e, base, dirs), reg));
    } catch (const ConfigError& err) {
      throw ConfigError(scene.file + ": [plugins] load: " + err.what());
    }
  }
  return out;
}

std::vector<LoadedPlugin> loaded_plugins(const StrategyRegistry& reg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  return state_of(reg).loaded;
}

}  // namespace sph
