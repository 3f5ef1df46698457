// Spindrift plugin SDK: the one header a plugin includes (docs/plugins.md).
//
// A plugin is a shared library that exports one C entry point, spindrift_plugin_entry,
// written for you by SPINDRIFT_PLUGIN(name, version, register_fn). The host (the
// `spindrift` program, libspindrift for embedders, the tests) dlopens the library,
// calls the entry point with its ABI version and layout fingerprint, and the entry
// point refuses to run register_fn unless both match what the plugin was compiled
// against. register_fn adds strategies (surface detector, split criterion, blending
// scheme) under string ids and per backend, through a PluginRegistrar:
//
//   void register_my_plugin(sph::PluginRegistrar& r) {
//     r.add_split("my_criterion", sph::Backend::Cpu,
//                 [](const sph::Params& p) { return std::make_unique<MyCriterion<sph::CpuExec>>(p); });
//   }
//   SPINDRIFT_PLUGIN("my_plugin", "1.0", register_my_plugin)
//
// A plugin does not link the engine's libraries: the few engine functions it calls
// (Params getters, the CUDA launch helper) are resolved when it is loaded, from the host
// that loads it (the `spindrift` executable exports them, and so does libspindrift.so),
// the way a Python extension module resolves the interpreter's API. The plugin and the
// host must be built with the same compiler family and C++ standard library, because
// strategies are C++ objects; the ABI version and the layout fingerprint catch builds
// against other engine headers, not against another standard library.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>

#include "core/config/params.h"
#include "core/exec/backend.h"
#include "core/strategy/strategy.h"

// Bumped whenever a type a plugin sees changes incompatibly (strategy interfaces,
// StrategyContext, the views, PluginRegistrar, the entry-point structs).
// 2: BlendingScheme::graph_safe(). 3: BlendingScheme::has_step_hook(), and changes the
// layout fingerprint cannot see: SceneConfig::fuse_integrate (in padding), Buffer's
// allocation tally, boundary grids without start/end arrays (StrategyContext::bnd).
// 4: SceneConfig::heavy_lanes and counting_sort, which fill padding and move the fields
// after them (fuse_integrate, cuda_graphs) without changing the size.
// 5: SceneConfig::neighbor_list (SceneConfig grows) and NeighborPack's list fields; also
// SceneConfig::background_writes, in padding after write_frames.
// 6: CUDA graphs emulated on the CPU backend (docs/plugins.md).
// 7: GridView::lanes_take_rows (GridView grows; a plugin's own walks read it) and
// SceneConfig::lane_split_rows, in padding after team_groups (performance.lane_split).
// 8: SceneConfig::lane_split_rows is a signed char that takes "auto" (-1, the default)
// until the world resolves it (World::scene() holds the resolved value); cells_per_h is 2
// by default.
// 9: AdaptivityConfig::split_clearance (SceneConfig grows).
// 10: AdaptivityConfig::multi_rate, SceneConfig::substep_lanes, SphConsts::search_margin.
// 11: SphConsts::search_skin (a device pointer) replaces search_margin.
#define SPINDRIFT_PLUGIN_ABI_VERSION 11u
// The entry point's name, looked up with dlsym.
#define SPINDRIFT_PLUGIN_ENTRY_NAME "spindrift_plugin_entry"

#if defined(_WIN32)
#define SPINDRIFT_PLUGIN_EXPORT __declspec(dllexport)
#else
#define SPINDRIFT_PLUGIN_EXPORT __attribute__((visibility("default")))
#endif

namespace sph {

// Where a plugin's strategies go. The host stages them and adds them to the registry
// only when the whole entry point succeeded and no id clashes with one already there,
// so a rejected plugin leaves nothing behind.
class PluginRegistrar {
 public:
  template <class I>
  using Factory = std::function<std::unique_ptr<I>(const Params&)>;
  virtual ~PluginRegistrar() = default;
  virtual void add_surface(const char* id, Backend b, Factory<SurfaceDetector> f) = 0;
  virtual void add_split(const char* id, Backend b, Factory<SplitCriterion> f) = 0;
  virtual void add_blending(const char* id, Backend b, Factory<BlendingScheme> f) = 0;
};

namespace plugin_detail {
constexpr uint64_t mix(uint64_t h, uint64_t v) {  // FNV-1a over the bytes of v
  for (int i = 0; i < 8; ++i) {
    h ^= (v >> (8 * i)) & 0xffu;
    h *= 0x100000001b3ull;
  }
  return h;
}
}  // namespace plugin_detail

// Fingerprint of the memory layout of everything a plugin and the host exchange. It
// changes when a field is added to one of these types even if nobody bumped
// SPINDRIFT_PLUGIN_ABI_VERSION, or when the two sides disagree on std::string or
// std::function (different standard libraries).
constexpr uint64_t plugin_layout_hash() {
  using plugin_detail::mix;
  uint64_t h = 0xcbf29ce484222325ull;
  const uint64_t sizes[] = {sizeof(StrategyContext), alignof(StrategyContext), offsetof(StrategyContext, camera),
                            offsetof(StrategyContext, fields), sizeof(ParticleView),  sizeof(GridView),
                            sizeof(BoundaryView),    sizeof(SphConsts),      sizeof(CameraState),
                            sizeof(FieldDesc),       sizeof(Params),         sizeof(std::string),
                            sizeof(PluginRegistrar::Factory<SplitCriterion>), sizeof(SceneConfig)};
  for (uint64_t s : sizes) h = mix(h, s);
  return h;
}

}  // namespace sph

extern "C" {

// What the host passes to the entry point. abi_version and struct_size come first and
// keep their place in every ABI version, so that any plugin can read them.
struct SpindriftPluginHost {
  uint32_t abi_version;
  uint32_t struct_size;
  uint64_t layout_hash;
  sph::PluginRegistrar* registrar;  // only valid during the call
  const char* plugin_path;          // the file being loaded
};

// What the entry point reports back. abi_version and layout_hash are always written,
// even when the entry point refuses (so that the host can say which versions differ).
struct SpindriftPluginInfo {
  uint32_t abi_version;
  uint32_t struct_size;
  uint64_t layout_hash;
  const char* name;     // static strings of the plugin
  const char* version;
  char error[512];      // set when the entry point returns SPINDRIFT_PLUGIN_FAILED
};

enum {
  SPINDRIFT_PLUGIN_OK = 0,
  SPINDRIFT_PLUGIN_ABI_MISMATCH = 1,  // nothing was registered
  SPINDRIFT_PLUGIN_FAILED = 2         // register_fn threw; info->error says why
};

typedef int (*SpindriftPluginEntry)(const SpindriftPluginHost* host, SpindriftPluginInfo* info);

}  // extern "C"

// Defines the entry point. register_fn: void(sph::PluginRegistrar&); it may throw
// (sph::ConfigError, std::exception): the message is passed to the host, which names the
// plugin file in its error.
#define SPINDRIFT_PLUGIN(NAME, VERSION, REGISTER_FN)                                                        \
  extern "C" SPINDRIFT_PLUGIN_EXPORT int spindrift_plugin_entry(const SpindriftPluginHost* host,           \
                                                                 SpindriftPluginInfo* info) {               \
    info->abi_version = SPINDRIFT_PLUGIN_ABI_VERSION;                                                       \
    info->struct_size = sizeof(SpindriftPluginInfo);                                                        \
    info->layout_hash = ::sph::plugin_layout_hash();                                                        \
    info->name = NAME;                                                                                      \
    info->version = VERSION;                                                                                \
    info->error[0] = '\0';                                                                                  \
    if (host->abi_version != SPINDRIFT_PLUGIN_ABI_VERSION || host->layout_hash != ::sph::plugin_layout_hash()) \
      return SPINDRIFT_PLUGIN_ABI_MISMATCH;                                                                 \
    try {                                                                                                   \
      REGISTER_FN(*host->registrar);                                                                        \
      return SPINDRIFT_PLUGIN_OK;                                                                           \
    } catch (const std::exception& e) {                                                                     \
      std::snprintf(info->error, sizeof(info->error), "%s", e.what());                                     \
    } catch (...) {                                                                                         \
      std::snprintf(info->error, sizeof(info->error), "unknown exception");                                \
    }                                                                                                       \
    return SPINDRIFT_PLUGIN_FAILED;                                                                         \
  }
