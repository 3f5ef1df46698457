// Deliberately broken plugins for tests/test_plugins.cpp. One source, one plugin per
// BAD_PLUGIN_KIND (a compile definition set in CMakeLists.txt):
//   1 duplicate_builtin  registers split "combined" (a built-in id)
//   2 duplicate_lod      registers split "camera_lod" (the example plugin's id)
//   3 throws             its registration function throws
//   4 abi_mismatch       hand-written entry point reporting ABI version 999
//   5 layout_mismatch    hand-written entry point with the right version, wrong layout hash
//   6 no_entry           exports no spindrift_plugin_entry
//   7 missing_symbol     references an engine function that does not exist
//   8 two_ids            registers two ids, the second of which is a duplicate ("combined"):
//                        the first must not be left behind
#include <stdexcept>

#include "core/exec/cpu_exec.h"
#include "plugins/sdk/spindrift_plugin.h"
#include "strategies/split/split_surface_only.h"

namespace {
[[maybe_unused]] void add(sph::PluginRegistrar& r, const char* id) {
  r.add_split(id, sph::Backend::Cpu,
              [](const sph::Params& p) { return std::make_unique<sph::SurfaceOnly<sph::CpuExec>>(p); });
}
}  // namespace

#if BAD_PLUGIN_KIND == 1
static void reg(sph::PluginRegistrar& r) { add(r, "combined"); }
SPINDRIFT_PLUGIN("duplicate_builtin", "0", reg)
#elif BAD_PLUGIN_KIND == 2
static void reg(sph::PluginRegistrar& r) { add(r, "camera_lod"); }
SPINDRIFT_PLUGIN("duplicate_lod", "0", reg)
#elif BAD_PLUGIN_KIND == 3
static void reg(sph::PluginRegistrar&) { throw std::runtime_error("license key not found (test plugin)"); }
SPINDRIFT_PLUGIN("throws", "0", reg)
#elif BAD_PLUGIN_KIND == 4 || BAD_PLUGIN_KIND == 5
extern "C" SPINDRIFT_PLUGIN_EXPORT int spindrift_plugin_entry(const SpindriftPluginHost* host,
                                                               SpindriftPluginInfo* info) {
  info->abi_version = BAD_PLUGIN_KIND == 4 ? 999u : SPINDRIFT_PLUGIN_ABI_VERSION;
  info->layout_hash = BAD_PLUGIN_KIND == 4 ? sph::plugin_layout_hash() : sph::plugin_layout_hash() ^ 1u;
  info->name = "mismatch";
  info->version = "0";
  add(*host->registrar, "abi_test_should_not_register");  // must be discarded by the host
  return SPINDRIFT_PLUGIN_OK;
}
#elif BAD_PLUGIN_KIND == 6
extern "C" SPINDRIFT_PLUGIN_EXPORT int spindrift_plugin_entry_misspelt(void) { return 0; }
#elif BAD_PLUGIN_KIND == 7
namespace sph {
int function_that_no_engine_has(int);  // declared, never defined anywhere
}
static void reg(sph::PluginRegistrar& r) {
  if (sph::function_that_no_engine_has(1)) add(r, "never");
}
SPINDRIFT_PLUGIN("missing_symbol", "0", reg)
#elif BAD_PLUGIN_KIND == 8
static void reg(sph::PluginRegistrar& r) {
  add(r, "two_ids_first");
  add(r, "combined");
}
SPINDRIFT_PLUGIN("two_ids", "0", reg)
#else
#error "set BAD_PLUGIN_KIND"
#endif
