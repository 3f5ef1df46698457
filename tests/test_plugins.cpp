// Plugins: loading by path, by name on the search path (--plugin-path directories and
// SPINDRIFT_PLUGIN_PATH), every rejection the loader promises (missing file, no entry
// point, ABI and layout mismatch, duplicate id against a built-in and against another
// plugin, a throwing registration, an unresolved engine symbol, partial registration),
// strict [plugins] keys, and the example camera_lod criterion splitting where it says
// (its launches counted in the engine's launch tally).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "plugins/host/plugin_loader.h"
#include "plugins/sdk/spindrift_plugin.h"
#include "strategies/builtin.h"
#include "tests/camera_lod_pool.h"
#include "tests/launches_of.h"
#include "tests/run_shell.h"

using namespace sph;
using spindrift_test::pool_scene;

namespace {

const std::string kLod = CAMERA_LOD_PLUGIN;  // $<TARGET_FILE:camera_lod>
std::string bad(const std::string& kind) { return std::string(BAD_PLUGIN_DIR) + "/libspindrift_bad_" + kind + ".so"; }
std::string lod_dir() { return std::filesystem::path(kLod).parent_path().string(); }

std::string load_error(const std::string& path, StrategyRegistry& reg) {
  try {
    load_plugin(path, reg);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

double dist(const FrameSnapshot& f, size_t i, const Vec3d& e) {
  double s = 0;
  for (int a = 0; a < 3; ++a) s += (f.position[3 * i + a] - e[a]) * (f.position[3 * i + a] - e[a]);
  return std::sqrt(s);
}

}  // namespace

TEST(Plugins, LoadsByPathAndRegistersItsStrategy) {
  StrategyRegistry reg;
  EXPECT_FALSE(reg.has(StrategyKind::Split, "camera_lod", Backend::Cpu));
  LoadedPlugin p = load_plugin(kLod, reg);
  EXPECT_EQ(p.name, "camera_lod");
  EXPECT_EQ(p.version, "1.0.0");
  ASSERT_FALSE(p.strategies.empty());
  EXPECT_EQ(p.strategies[0], "split camera_lod (cpu)");
  EXPECT_TRUE(reg.has(StrategyKind::Split, "camera_lod", Backend::Cpu));
  EXPECT_TRUE(reg.has(StrategyKind::Split, "combined", Backend::Cpu));  // built-ins came first
  // Loading the same file again (under another spelling of its path) is a no-op.
  EXPECT_NO_THROW(load_plugin(lod_dir() + "/./libspindrift_camera_lod.so", reg));
  EXPECT_EQ(loaded_plugins(reg).size(), 1u);
}

TEST(Plugins, FoundByNameOnThePluginPathAndInTheEnvironment) {
  SceneConfig sc = load_scene_from_string(pool_scene("type = \"camera_lod\"", "[plugins]\nload = [\"camera_lod\"]"),
                                          "pool.toml");
  ASSERT_EQ(sc.plugins.size(), 1u);
  {
    StrategyRegistry reg;
    auto loaded = load_plugins_for_scene(sc, {lod_dir()}, reg);  // like --plugin-path DIR
    ASSERT_EQ(loaded.size(), 1u);
    EXPECT_TRUE(reg.has(StrategyKind::Split, "camera_lod", Backend::Cpu));
  }
  {
    StrategyRegistry reg;
    ::setenv("SPINDRIFT_PLUGIN_PATH", ("/nonexistent/dir:" + lod_dir()).c_str(), 1);
    auto loaded = load_plugins_for_scene(sc, {}, reg);
    ::unsetenv("SPINDRIFT_PLUGIN_PATH");
    ASSERT_EQ(loaded.size(), 1u);
    EXPECT_TRUE(reg.has(StrategyKind::Split, "camera_lod", Backend::Cpu));
  }
  {
    StrategyRegistry reg;  // a plugin-path entry that is a file is loaded directly
    SceneConfig none = load_scene_from_string(pool_scene("type = \"camera_lod\""), "pool.toml");
    EXPECT_EQ(load_plugins_for_scene(none, {kLod}, reg).size(), 1u);
    EXPECT_TRUE(reg.has(StrategyKind::Split, "camera_lod", Backend::Cpu));
  }
  {
    StrategyRegistry reg;  // not on the search path: the message lists where it looked
    std::string msg;
    try {
      load_plugins_for_scene(sc, {"/tmp"}, reg);
    } catch (const ConfigError& e) {
      msg = e.what();
    }
    EXPECT_TRUE(contains(msg, "pool.toml: [plugins] load: plugin 'camera_lod': not found")) << msg;
    EXPECT_TRUE(contains(msg, "/tmp")) << msg;
    EXPECT_TRUE(contains(msg, "--plugin-path")) << msg;
  }
}

TEST(Plugins, ScenePathsAreRelativeToTheSceneFile) {
  namespace fs = std::filesystem;
  fs::path dir = fs::temp_directory_path() / "spindrift_plugin_rel";
  fs::create_directories(dir / "sub");
  fs::copy_file(kLod, dir / "sub" / "lod.so", fs::copy_options::overwrite_existing);
  SceneConfig sc = load_scene_from_string(pool_scene("type = \"camera_lod\"", "[plugins]\nload = [\"sub/lod.so\"]"),
                                          (dir / "scene.toml").string());
  StrategyRegistry reg;
  EXPECT_EQ(load_plugins_for_scene(sc, {}, reg).size(), 1u);
  SceneConfig missing = load_scene_from_string(
      pool_scene("type = \"camera_lod\"", "[plugins]\nload = [\"sub/none.so\"]"), (dir / "scene.toml").string());
  std::string msg;
  try {
    load_plugins_for_scene(missing, {}, reg);
  } catch (const ConfigError& e) {
    msg = e.what();
  }
  EXPECT_TRUE(contains(msg, (dir / "sub" / "none.so").string())) << msg;
  EXPECT_TRUE(contains(msg, "file not found")) << msg;
}

TEST(Plugins, SceneKeysAreStrict) {
  SceneConfig sc = load_scene_from_string(pool_scene("type = \"combined\"", "[plugins]\nlaod = [\"x\"]"), "s.toml");
  std::string msg;
  try {
    sc.root.finish();
  } catch (const ConfigError& e) {
    msg = e.what();
  }
  EXPECT_TRUE(contains(msg, "plugins.laod")) << msg;
  EXPECT_TRUE(contains(msg, "load")) << msg;  // did you mean
  EXPECT_THROW(load_scene_from_string(pool_scene("type = \"combined\"", "[plugins]\nload = \"x\""), "s.toml"),
               ConfigError);
  EXPECT_THROW(load_scene_from_string(pool_scene("type = \"combined\"", "[plugins]\nload = [\"\"]"), "s.toml"),
               ConfigError);
}

TEST(Plugins, MissingFileIsNamed) {
  StrategyRegistry reg;
  std::string msg = load_error("/nonexistent/libspindrift_nothing.so", reg);
  EXPECT_TRUE(contains(msg, "plugin '/nonexistent/libspindrift_nothing.so': file not found")) << msg;
}

TEST(Plugins, MissingEntryPointIsNamed) {
  StrategyRegistry reg;
  std::string msg = load_error(bad("no_entry"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_no_entry.so")) << msg;
  EXPECT_TRUE(contains(msg, "no entry point 'spindrift_plugin_entry'")) << msg;
}

TEST(Plugins, AbiMismatchIsRejectedAndRegistersNothing) {
  StrategyRegistry reg;
  std::string msg = load_error(bad("abi_mismatch"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_abi_mismatch.so': ABI mismatch: plugin ABI version 999, engine ABI "
                            "version " + std::to_string(SPINDRIFT_PLUGIN_ABI_VERSION) + ";")) << msg;
  EXPECT_TRUE(contains(msg, "rebuild the plugin")) << msg;
  EXPECT_FALSE(reg.has(StrategyKind::Split, "abi_test_should_not_register", Backend::Cpu));
  msg = load_error(bad("layout_mismatch"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_layout_mismatch.so': ABI mismatch")) << msg;
  EXPECT_TRUE(contains(msg, "layout differs")) << msg;
  EXPECT_FALSE(reg.has(StrategyKind::Split, "abi_test_should_not_register", Backend::Cpu));
}

TEST(Plugins, DuplicateIdsAreRejectedNamingBothSides) {
  StrategyRegistry reg;
  std::string msg = load_error(bad("duplicate_builtin"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_duplicate_builtin.so': duplicate id: split strategy 'combined' (cpu) "
                            "is already registered by a built-in")) << msg;
  load_plugin(kLod, reg);
  msg = load_error(bad("duplicate_lod"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_duplicate_lod.so': duplicate id: split strategy 'camera_lod' (cpu) is "
                            "already registered by plugin '")) << msg;
  EXPECT_TRUE(contains(msg, "libspindrift_camera_lod.so'")) << msg;
  // All or nothing: a plugin whose second id clashes leaves its first one out too.
  msg = load_error(bad("two_ids"), reg);
  EXPECT_TRUE(contains(msg, "duplicate id: split strategy 'combined'")) << msg;
  EXPECT_FALSE(reg.has(StrategyKind::Split, "two_ids_first", Backend::Cpu));
}

TEST(Plugins, RegistrationFailuresAndUnresolvedSymbolsAreNamed) {
  StrategyRegistry reg;
  std::string msg = load_error(bad("throws"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_throws.so': registration failed: license key not found")) << msg;
  msg = load_error(bad("missing_symbol"), reg);
  EXPECT_TRUE(contains(msg, "libspindrift_bad_missing_symbol.so': cannot be loaded")) << msg;
  EXPECT_TRUE(contains(msg, "function_that_no_engine_has")) << msg;  // dlerror names the symbol
}

TEST(Plugins, UnknownIdListsTheAvailableOnes) {
  register_builtin_strategies(StrategyRegistry::global());
  load_plugin(kLod);
  SceneConfig sc = load_scene_from_string(pool_scene("type = \"camera_lodd\""), "pool.toml");
  std::string msg;
  try {
    World::create(sc, Backend::Cpu);
  } catch (const ConfigError& e) {
    msg = e.what();
  }
  EXPECT_TRUE(contains(msg, "unknown split strategy 'camera_lodd'")) << msg;
  EXPECT_TRUE(contains(msg, "did you mean 'camera_lod'")) << msg;
  EXPECT_TRUE(contains(msg, "'combined'")) << msg;  // the list of available ids
  EXPECT_TRUE(contains(msg, "--plugin-path")) << msg;  // and where plugin ids come from
}

TEST(Plugins, BadParametersOfAPluginStrategyNameTheKey) {
  load_plugin(kLod);
  SceneConfig sc = load_scene_from_string(
      pool_scene("type = \"camera_lod\"\nsplit_distance = 0.5\nmerge_distance = 0.3"), "pool.toml");
  std::string msg;
  try {
    World::create(sc, Backend::Cpu);
  } catch (const ConfigError& e) {
    msg = e.what();
  }
  EXPECT_TRUE(contains(msg, "strategies.split.merge_distance")) << msg;
}

// The example plugin does what its header says: after one decision, every default-state
// low-resolution particle within split_distance of the eye has split and no particle
// beyond it is high resolution. The built-in surface_only criterion on the same scene
// refines the surface along the whole pool, far from the camera.
TEST(Plugins, CameraLodSplitsNearTheCameraOnly) {
  register_builtin_strategies(StrategyRegistry::global());
  load_plugin(kLod);
  const double d_split = 0.45, d_merge = 0.6;
  SceneConfig sc = load_scene_from_string(
      pool_scene("type = \"camera_lod\"\nsplit_distance = 0.45\nmerge_distance = 0.6"), "pool.toml");
  auto w = World::create(sc, Backend::Cpu);
  sc.root.finish();
  const Vec3d eye = w->camera().eye;
  w->step();
  w->step();
  FrameSnapshot f = w->snapshot();
  ASSERT_FALSE(f.state.empty());
  int64_t near_hi = 0, far_hi = 0, near_lo_default = 0, n_near = 0;
  const double tol = 0.5 * sc.spacing;  // children sit split_offset * dx from the parent
  for (size_t i = 0; i < f.count(); ++i) {
    double d = dist(f, i, eye);
    if (d < d_split - tol) ++n_near;
    if (f.level[i] == 1 && d < d_split + tol) ++near_hi;
    if (f.level[i] == 1 && d >= d_split + tol) ++far_hi;
    if (f.level[i] == 0 && f.state[i] == 0 && d < d_split - tol) ++near_lo_default;
  }
  EXPECT_GT(n_near, 100);
  EXPECT_GT(near_hi, 8 * 50);        // many particles split...
  EXPECT_EQ(far_hi, 0);              // ...none of them far from the camera
  EXPECT_EQ(near_lo_default, 0);     // and no near low-res particle was left out
  EXPECT_GT(w->stats().splits, 50);

  // The plugin's own launches reach the engine's launch tally (scene_bench --launches):
  // the hook lives in the engine, not in a copy inside the plugin.
  std::map<std::string, int> tally = spindrift_test::launches_of(*w, 1);
  int all_launches = 0;
  for (const auto& [name, n] : tally) all_launches += n;
  EXPECT_GT(all_launches, 10);
  EXPECT_GE(tally["split_camera_lod"], 1);

  // Control: surface_only refines the whole free surface, also far from the camera.
  SceneConfig sc2 = load_scene_from_string(pool_scene("type = \"surface_only\""), "pool.toml");
  auto w2 = World::create(sc2, Backend::Cpu);
  w2->step();
  w2->step();
  FrameSnapshot g = w2->snapshot();
  int64_t far_hi2 = 0;
  for (size_t i = 0; i < g.count(); ++i)
    if (g.level[i] == 1 && dist(g, i, eye) > d_merge) ++far_hi2;
  EXPECT_GT(far_hi2, 100);
}

// Hysteresis: moving the camera so that the refined particles lie between split_distance
// and merge_distance changes nothing; moving it far away merges them back.
TEST(Plugins, CameraLodHysteresisAndMergeWhenTheCameraLeaves) {
  register_builtin_strategies(StrategyRegistry::global());
  load_plugin(kLod);
  // Fast blending (4 steps of 0.25) so that split children settle within the test.
  std::string text = pool_scene("type = \"camera_lod\"\nsplit_distance = 0.3\nmerge_distance = 0.6");
  text.replace(text.find("enabled = true"), 14, "enabled = true\ndelta_lambda = 0.25");
  SceneConfig sc = load_scene_from_string(text, "pool.toml");
  auto w = World::create(sc, Backend::Cpu);
  for (int i = 0; i < 6; ++i) w->step();  // split, and the children blend in (4 steps of 0.25)
  WorldStats s0 = w->stats();
  ASSERT_GT(s0.per_level[1], 0);
  ASSERT_EQ(s0.merges, 0);
  // Step back by 0.25 m: the refined particles (within 0.3 m of the old eye) are now
  // 0.25..0.55 m away, inside the band [0.3, 0.6]: nothing merges.
  CameraState cam = w->camera();
  cam.eye[0] -= 0.25;
  cam.target[0] -= 0.25;
  w->set_camera(cam);
  for (int i = 0; i < 6; ++i) w->step();
  WorldStats s1 = w->stats();
  EXPECT_EQ(s1.merges, 0);
  EXPECT_EQ(s1.splits, s0.splits) << "nothing lies within split_distance of the moved eye";
  // Fly away: everything is beyond merge_distance and merges back.
  cam.eye = {5.0, 0.05, 0.1};
  cam.target = {6.0, 0.05, 0.1};
  w->set_camera(cam);
  for (int i = 0; i < 12; ++i) w->step();
  WorldStats s2 = w->stats();
  EXPECT_GT(s2.merges, 0);
  EXPECT_LT(s2.per_level[1], s1.per_level[1]);
}

// spindrift run --plugin-path: a directory is searched for the scene's names, a broken
// plugin is a bad-input error (exit 2) naming the file.
TEST(Plugins, CommandLinePluginPath) {
  namespace fs = std::filesystem;
  fs::path dir = fs::temp_directory_path() / "spindrift_plugin_cli";
  fs::create_directories(dir);
  std::string scene = (dir / "pool.toml").string();
  {
    std::string text = pool_scene("type = \"camera_lod\"\nsplit_distance = 0.45",
                                  "[plugins]\nload = [\"camera_lod\"]\n[time]\nend = 0.002\n[output]\nwrite_frames = "
                                  "false\n");
    FILE* f = std::fopen(scene.c_str(), "w");
    ASSERT_TRUE(f);
    std::fputs(text.c_str(), f);
    std::fclose(f);
  }
  const std::string base = "run " + scene + " --backend cpu --progress none --out " + (dir / "out").string();
  spindrift_test::Result r = spindrift_test::run(base + " --plugin-path " + lod_dir());
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "spindrift: plugin camera_lod 1.0.0 from ")) << r.out;
  EXPECT_TRUE(contains(r.out, "level1")) << r.out;
  r = spindrift_test::run(base);
  EXPECT_EQ(r.code, 2) << r.out;  // not on any search path
  EXPECT_TRUE(contains(r.out, "plugin 'camera_lod': not found")) << r.out;
  r = spindrift_test::run(base + " --plugin-path " + bad("abi_mismatch") + " --plugin-path " + lod_dir());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "libspindrift_bad_abi_mismatch.so': ABI mismatch")) << r.out;
}
