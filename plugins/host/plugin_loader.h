// Loads strategy plugins (shared libraries built with plugins/sdk) into a registry.
//
// Where plugins come from (docs/plugins.md):
//  - the scene:                [plugins] load = ["camera_lod", "../build/libfoo.so"]
//  - the command line:         spindrift run --plugin-path DIR_OR_FILE (repeatable)
//  - the environment:          SPINDRIFT_PLUGIN_PATH=DIR_OR_FILE:DIR_OR_FILE
//  - the C API:                spd_create_options.plugin_paths
// A plugin-path entry that is a file is loaded; one that is a directory is searched for
// the names in [plugins] load. A load entry with a '/' (or ending in .so) is a path,
// relative to the scene file's directory; a bare name N is looked for as
// libspindrift_N.so, libN.so, N.so and N in each search directory, in order.
//
// Every failure is a ConfigError naming the file: missing file, a library dlopen refuses
// (with the unresolved symbol), no spindrift_plugin_entry, an ABI or layout mismatch,
// an id that is already registered (and by whom), or an exception from the plugin's
// registration function. A rejected plugin registers nothing. Loading the same file
// again is a no-op. Libraries are never unloaded (strategies made by them may live
// until the process ends). Thread-safe (one process-wide lock).
#pragma once
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/strategy/registry.h"

namespace sph {

struct LoadedPlugin {
  std::string path;     // canonical path of the file
  std::string name, version;
  std::vector<std::string> strategies;  // "split camera_lod (cpu)", ...
};

// Loads one plugin file into `reg` (after the built-in strategies, so that a plugin
// cannot silently shadow one). Returns what it registered.
LoadedPlugin load_plugin(const std::string& path, StrategyRegistry& reg = StrategyRegistry::global());

// SPINDRIFT_PLUGIN_PATH split at ':' (empty entries dropped).
std::vector<std::string> plugin_path_from_env();

// Resolves a [plugins] load entry (see the top of this file); throws ConfigError listing
// every place it looked.
std::string resolve_plugin(const std::string& entry, const std::string& base_dir,
                           const std::vector<std::string>& search_dirs);

// Loads the plugin-path files, then every [plugins] load entry of the scene (searched in
// the plugin-path directories, then SPINDRIFT_PLUGIN_PATH's). Call before World::create.
std::vector<LoadedPlugin> load_plugins_for_scene(const SceneConfig& scene,
                                                 const std::vector<std::string>& plugin_path = {},
                                                 StrategyRegistry& reg = StrategyRegistry::global());

// Every plugin loaded so far into `reg`, in load order.
std::vector<LoadedPlugin> loaded_plugins(const StrategyRegistry& reg = StrategyRegistry::global());

}  // namespace sph
