// Scene/parameter loader: derived values, strict checking (types, ranges, unknown keys,
// geometry, CFL), --set overrides and TOML round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/config/scene.h"
#include "core/physics/kernels.h"

namespace sph {
namespace {

const std::string kFile = "scenes/x.toml";

// Small tank, one block of water, explicit sound speed so dt is easy to predict.
const std::string kBase = R"([scene]
name = "tank"

[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 0.5]

[resolution]
spacing = 0.02

[[fluid]]
name = "water"
min = [0.0, 0.0, 0.0]
max = [0.4, 0.6, 0.5]

[physics]
sound_speed = 20.0

[time]
dt = "auto"
end = 0.5
)";

// Inserts `line` right after the first line that equals `header`.
std::string with(std::string text, const std::string& header, const std::string& line) {
  size_t at = text.find(header + "\n");
  if (at == std::string::npos) ADD_FAILURE() << "no header " << header;
  at += header.size() + 1;
  return text.insert(at, line + "\n");
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  size_t at = text.find(from);
  if (at == std::string::npos) ADD_FAILURE() << "no text " << from;
  return text.replace(at, from.size(), to);
}

// 1-based line of the first line containing `needle`.
int line_of(const std::string& text, const std::string& needle) {
  size_t at = text.find(needle);
  if (at == std::string::npos) ADD_FAILURE() << "no text " << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
}

std::string at_line(int line) { return kFile + ":" + std::to_string(line) + ":"; }

// The ConfigError message of f(), or a test failure if it does not throw one.
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError";
  return "";
}

std::string load_error(const std::string& text, const std::vector<std::string>& overrides = {}) {
  return error_of([&] { load_scene_from_string(text, kFile, overrides); });
}

std::string finish_error(const std::string& text, const std::vector<std::string>& overrides = {}) {
  SceneConfig sc = load_scene_from_string(text, kFile, overrides);
  return error_of([&] { sc.root.finish(); });
}

constexpr auto npos = std::string::npos;

// --- valid scenes -----------------------------------------------------------------------

TEST(SceneConfig, MinimalSceneLoadsWithDefaultsAndDerivedValues) {
  SceneConfig sc = load_scene_from_string(kBase, kFile);
  EXPECT_NO_THROW(sc.root.finish());
  EXPECT_EQ(sc.name, "tank");
  EXPECT_EQ(sc.file, kFile);
  EXPECT_TRUE(sc.open_top);
  EXPECT_EQ(sc.up_axis, 1);
  EXPECT_DOUBLE_EQ(sc.spacing, 0.02);
  EXPECT_EQ(sc.target_count, 0);
  EXPECT_DOUBLE_EQ(sc.h_ratio, 2.0);
  ASSERT_EQ(sc.fluids.size(), 1u);
  EXPECT_EQ(sc.fluids[0].name, "water");
  EXPECT_DOUBLE_EQ(sc.fluids[0].max[1], 0.6);
  EXPECT_DOUBLE_EQ(sc.rho0, 1000.0);
  EXPECT_DOUBLE_EQ(sc.gamma, 7.0);
  EXPECT_DOUBLE_EQ(sc.sound_speed, 20.0);
  EXPECT_DOUBLE_EQ(sc.B, 1000.0 * 20.0 * 20.0 / 7.0);
  EXPECT_DOUBLE_EQ(sc.dt, 0.4 * 0.04 / 20.0);  // auto: cfl * h / c0
  EXPECT_DOUBLE_EQ(sc.end_time, 0.5);
  EXPECT_DOUBLE_EQ(sc.frame_rate, 30.0);
  EXPECT_DOUBLE_EQ(sc.fluid_height(), 0.6);
  EXPECT_FALSE(sc.adaptivity.enabled);
  EXPECT_EQ(sc.frame_every, 1);
  EXPECT_TRUE(sc.background_writes);
  EXPECT_EQ(sc.neighbor_list, -1);  // "auto": 64 slots on the CPU backend, on CUDA by lanes
  EXPECT_EQ(sc.neighbor_list_slots(false), SceneConfig::kAutoNeighborListCpu);
  EXPECT_EQ(sc.neighbor_list_slots(true), 0);
  // On the CUDA backend "auto" resolves with the world's lanes and capacity: off at one
  // lane or with the row bits, 32 slots per lane where the list takes at most 256 MiB,
  // else 24 or 16 per lane, else off. The CPU backend keeps its 64.
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 1, 32768), 0);
  EXPECT_EQ(sc.neighbor_list_slots(true, true, 4, 32768), 0);
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 4, 32768), 128);
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 8, 196608), 256);      // split_merge's capacity: 201 MB
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 8, 300000), 192);      // 32 per lane: 307 MB
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 8, 450000), 128);      // 24 per lane: 346 MB
  EXPECT_EQ(sc.neighbor_list_slots(true, false, 8, 600000), 0);        // 16 per lane: 307 MB
  EXPECT_EQ(sc.neighbor_list_slots(false, false, 8, 196608), SceneConfig::kAutoNeighborListCpu);
  EXPECT_EQ(sc.neighbor_list_slots(false, true, 1, 32768), 0);
  EXPECT_EQ(sc.camera.width, 1280);
  EXPECT_DOUBLE_EQ(sc.camera.up[1], 1.0);
}

TEST(SceneConfig, NameDefaultsToFileStemAndFluidNameToIndex) {
  std::string text = replaced(kBase, "[scene]\nname = \"tank\"\n", "");
  text = replaced(text, "name = \"water\"\n", "");
  SceneConfig sc = load_scene_from_string(text, "scenes/paper/dam_break.toml");
  EXPECT_EQ(sc.name, "dam_break");
  EXPECT_EQ(sc.fluids[0].name, "fluid0");
}

TEST(SceneConfig, TargetCountDerivesSpacing) {
  std::string text = replaced(kBase, "spacing = 0.02", "target_count = 35000");
  SceneConfig sc = load_scene_from_string(text, kFile);
  EXPECT_EQ(sc.target_count, 35000);
  EXPECT_NEAR(sc.spacing, std::cbrt(0.4 * 0.6 * 0.5 / 35000.0), 1e-15);
  EXPECT_NO_THROW(sc.root.finish());
}

TEST(SceneConfig, BulkModulusGivesSoundSpeed) {
  std::string text = replaced(kBase, "sound_speed = 20.0", "B = 50000\ngamma = 5");
  SceneConfig sc = load_scene_from_string(text, kFile);
  EXPECT_DOUBLE_EQ(sc.B, 50000.0);
  EXPECT_DOUBLE_EQ(sc.sound_speed, std::sqrt(50000.0 * 5.0 / 1000.0));
}

TEST(SceneConfig, SoundSpeedDefaultsToTenTimesFreeFallSpeed) {
  std::string text = replaced(kBase, "sound_speed = 20.0", "rho0 = 998");
  SceneConfig sc = load_scene_from_string(text, kFile);
  double c0 = 10.0 * std::sqrt(2.0 * 9.81 * 0.6);
  EXPECT_NEAR(sc.sound_speed, c0, 1e-12);
  EXPECT_NEAR(sc.B, 998.0 * c0 * c0 / 7.0, 1e-6);
  EXPECT_NEAR(sc.dt, 0.4 * 0.04 / c0, 1e-15);
}

TEST(SceneConfig, IntegerAcceptedWhereFloatExpected) {
  SceneConfig sc = load_scene_from_string(replaced(kBase, "sound_speed = 20.0", "sound_speed = 25"), kFile);
  EXPECT_DOUBLE_EQ(sc.sound_speed, 25.0);
}

TEST(SceneConfig, AdaptivityHalvesMinimumSupportRadius) {
  std::string text = kBase + "\n[adaptivity]\nenabled = true\ncapacity_factor = 8\n";
  SceneConfig sc = load_scene_from_string(text, kFile);
  EXPECT_TRUE(sc.adaptivity.enabled);
  EXPECT_DOUBLE_EQ(sc.adaptivity.capacity_factor, 8.0);
  EXPECT_DOUBLE_EQ(sc.h_min(), 0.02);
  EXPECT_DOUBLE_EQ(sc.dt, 0.4 * 0.02 / 20.0);
}

// A two-scale scene's particle capacity (capacity_factor times its fluid particles) must
// stay within the 32-bit particle indices: 35.4 million particles (spacing 1.5 mm) times 64
// is refused at load time naming the key; times 32 (1.13e9) loads.
TEST(SceneConfig, AdaptiveCapacityBeyond32BitIndicesIsRefused) {
  const std::string fine = replaced(kBase, "spacing = 0.02", "spacing = 0.0015");
  std::string msg = load_error(fine + "\n[adaptivity]\nenabled = true\ncapacity_factor = 64\n");
  EXPECT_NE(msg.find("key 'adaptivity.capacity_factor'"), npos) << msg;
  EXPECT_NE(msg.find("32-bit indices"), npos) << msg;
  EXPECT_NE(msg.find("raise resolution.spacing"), npos) << msg;
  SceneConfig sc = load_scene_from_string(fine + "\n[adaptivity]\nenabled = true\ncapacity_factor = 32\n", kFile);
  EXPECT_DOUBLE_EQ(sc.adaptivity.capacity_factor, 32.0);
  // single-scale scenes have no capacity factor to check
  load_scene_from_string(fine + "\n[adaptivity]\nenabled = false\ncapacity_factor = 64\n", kFile);
}

TEST(SceneConfig, ObstaclesProbesAndCameraKeys) {
  std::string text = kBase + R"(
[[obstacle]]
name = "pillar"
type = "cylinder"
base = [0.7, 0.0, 0.25]
radius = 0.05
height = 0.3

[[obstacle]]
name = "step"
min = [0.9, 0.0, 0.0]
max = [1.0, 0.1, 0.5]

[[probe]]
name = "front"
type = "front"
direction = -1

[[probe]]
name = "gauge_1"
type = "height"
point = [0.5, 0.0, 0.25]

[[probe]]
name = "load"
type = "force"
obstacle = "pillar"

[camera]
eye = [1, 1, 2]
target = [0.5, 0.2, 0.25]

[[camera.key]]
time = 0.0
eye = [1, 1, 2]
target = [0.5, 0.2, 0.25]

[[camera.key]]
time = 0.5
eye = [2, 1, 2]
target = [0.5, 0.2, 0.25]
)";
  SceneConfig sc = load_scene_from_string(text, kFile);
  EXPECT_NO_THROW(sc.root.finish());
  ASSERT_EQ(sc.obstacles.size(), 2u);
  const Obstacle& cyl = sc.obstacles[0];
  EXPECT_EQ(cyl.type, Obstacle::Type::Cylinder);
  EXPECT_DOUBLE_EQ(cyl.min[0], 0.65);
  EXPECT_DOUBLE_EQ(cyl.max[0], 0.75);
  EXPECT_DOUBLE_EQ(cyl.min[1], 0.0);
  EXPECT_DOUBLE_EQ(cyl.max[1], 0.3);
  EXPECT_DOUBLE_EQ(cyl.max[2], 0.3);
  EXPECT_EQ(sc.obstacles[1].type, Obstacle::Type::Box);  // type defaults to box
  ASSERT_EQ(sc.probes.size(), 3u);
  EXPECT_EQ(sc.probes[0].type, ProbeType::Front);
  EXPECT_EQ(sc.probes[0].axis, 0);
  EXPECT_EQ(sc.probes[0].direction, -1);
  EXPECT_DOUBLE_EQ(sc.probes[0].spray_min_neighbors, 4.0);
  EXPECT_EQ(sc.probes[1].type, ProbeType::Height);
  EXPECT_DOUBLE_EQ(sc.probes[1].point[0], 0.5);
  EXPECT_EQ(sc.probes[2].obstacle, "pillar");
  ASSERT_EQ(sc.camera.keys.size(), 2u);
  EXPECT_DOUBLE_EQ(sc.camera.keys[1].eye[0], 2.0);
}

TEST(SceneConfig, CylinderBoundingBoxCornerDoesNotCountAsOverlap) {
  // The block touches the cylinder's bounding box near its corner, not the disc.
  std::string text = kBase + R"(
[[obstacle]]
name = "pillar"
type = "cylinder"
base = [0.46, 0.0, 0.56]
radius = 0.08
height = 0.3
)";
  text = replaced(text, "max = [1.0, 1.0, 0.5]", "max = [1.0, 1.0, 1.0]");
  EXPECT_NO_THROW(load_scene_from_string(text, kFile));
  EXPECT_NE(load_error(replaced(text, "radius = 0.08", "radius = 0.1")).find("overlaps obstacle 'pillar'"), npos);
}

TEST(SceneConfig, LoadsFromFile) {
  auto path = std::filesystem::temp_directory_path() / "spindrift_test_config_scene.toml";
  {
    std::ofstream f(path);
    f << replaced(kBase, "[scene]\nname = \"tank\"\n", "");
  }
  SceneConfig sc = load_scene(path.string(), {"physics.rho0=500"});
  EXPECT_EQ(sc.name, "spindrift_test_config_scene");
  EXPECT_DOUBLE_EQ(sc.rho0, 500.0);
  std::filesystem::remove(path);
}

// --- unknown keys -------------------------------------------------------------------------

TEST(SceneConfig, UnknownKeyRejectedByFinishWithSuggestion) {
  std::string text = with(kBase, "[physics]", "rho00 = 1000");
  std::string msg = finish_error(text);
  EXPECT_NE(msg.find("physics.rho00"), npos) << msg;
  EXPECT_NE(msg.find("did you mean 'rho0'"), npos) << msg;
  EXPECT_NE(msg.find(at_line(line_of(text, "rho00"))), npos) << msg;
}

TEST(SceneConfig, FinishListsEveryUnknownKey) {
  std::string text = with(kBase, "[[fluid]]", "velocty = [1, 0, 0]");
  text = with(text, "[time]", "cfl = 0.3");
  text += "\n[adaptivty]\nenabled = true\n\n[totally_unrelated]\nx = 1\n";
  std::string msg = finish_error(text);
  EXPECT_NE(msg.find("4 unknown keys"), npos) << msg;
  EXPECT_NE(msg.find(at_line(line_of(text, "velocty")) +
                     "1: unknown key 'fluid[0].velocty' (did you mean 'velocity'?)"),
            npos)
      << msg;
  EXPECT_NE(msg.find("'time.cfl'"), npos) << msg;
  EXPECT_NE(msg.find("'adaptivty' (did you mean 'adaptivity'?)"), npos) << msg;
  // A whole unread table is reported once, not key by key, and nothing is close to it.
  EXPECT_NE(msg.find("unknown key 'totally_unrelated'"), npos) << msg;
  EXPECT_EQ(msg.find("'totally_unrelated' ("), npos) << msg;
  EXPECT_EQ(msg.find("totally_unrelated.x"), npos) << msg;
}

TEST(SceneConfig, KeyOfAnotherProbeTypeIsLeftForFinish) {
  std::string text = kBase + "\n[[probe]]\nname = \"h\"\ntype = \"height\"\npoint = [0.5, 0, 0.2]\naxis = \"y\"\n";
  std::string msg = finish_error(text);
  EXPECT_NE(msg.find("probe[0].axis"), npos) << msg;
  EXPECT_NE(msg.find(at_line(line_of(text, "axis = "))), npos) << msg;
}

TEST(SceneConfig, StrategiesTablesAreLeftForOtherModules) {
  std::string text = kBase + "\n[strategies]\nneighbors = \"grid\"\n";
  SceneConfig sc = load_scene_from_string(text, kFile);
  EXPECT_NE(error_of([&] { sc.root.finish(); }).find("'strategies'"), npos);
  Params s = sc.root.table("strategies");
  EXPECT_EQ(s.get_string("neighbors"), "grid");
  EXPECT_NO_THROW(sc.root.finish());
}

// --- types, ranges, required keys -----------------------------------------------------------

TEST(SceneConfig, WrongTypeNamesKeyAndLine) {
  std::string text = replaced(kBase, "sound_speed = 20.0", "rho0 = \"heavy\"");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "rho0 ="))), npos) << msg;
  EXPECT_NE(msg.find("key 'physics.rho0': expected a float, got string"), npos) << msg;
}

TEST(SceneConfig, WrongTypeInArrayOfTables) {
  std::string text = kBase + "\n[[fluid]]\nmin = [0.5, 0, 0]\nmax = [0.6, \"top\", 0.2]\n";
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "\"top\""))), npos) << msg;
  EXPECT_NE(msg.find("key 'fluid[1].max': element 1 is a string"), npos) << msg;
}

TEST(SceneConfig, OutOfRangeValues) {
  std::string text = with(kBase, "[physics]", "gamma = 12");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "gamma"))), npos) << msg;
  EXPECT_NE(msg.find("key 'physics.gamma': 12 is out of range [1, 10]"), npos) << msg;

  msg = load_error(with(kBase, "[resolution]", "h_ratio = 1.2"));
  EXPECT_NE(msg.find("key 'resolution.h_ratio': 1.2 is out of range (1.2, 4]"), npos) << msg;

  msg = load_error(replaced(kBase, "sound_speed = 20.0", "rho0 = -1"));
  EXPECT_NE(msg.find("key 'physics.rho0': -1 is out of range (must be > 0)"), npos) << msg;

  msg = load_error(kBase + "\n[output]\nframe_every = 0\n");
  EXPECT_NE(msg.find("key 'output.frame_every': 0 is out of range (must be >= 1)"), npos) << msg;

  msg = load_error(kBase + "\n[camera]\nwidth = 8\n");
  EXPECT_NE(msg.find("key 'camera.width': 8 is out of range [16, 8192]"), npos) << msg;

  msg = load_error(with(kBase, "[time]", "cfl_number = nan"));
  EXPECT_NE(msg.find("key 'time.cfl_number': nan is out of range (0, 1]"), npos) << msg;
}

TEST(SceneConfig, EnumErrorListsChoices) {
  std::string msg = load_error(kBase + "\n[[probe]]\nname = \"p\"\ntype = \"hieght\"\n");
  EXPECT_NE(msg.find("key 'probe[0].type': 'hieght' is not one of 'front', 'height', 'pressure', 'force'"), npos)
      << msg;
  EXPECT_NE(msg.find("did you mean 'height'?"), npos) << msg;
}

TEST(SceneConfig, RequiredKeyMissing) {
  std::string msg = load_error(replaced(kBase, "min = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 0.5]", "max = [1, 1, 1]"));
  EXPECT_EQ(msg, kFile + ":4:2: key 'domain.min' is required (a [x, y, z] array in metres)");  // at [domain]
  msg = load_error(replaced(kBase, "[domain]", "[domian]"));
  EXPECT_NE(msg.find("key 'domain' is required"), npos) << msg;
}

TEST(SceneConfig, SpacingAndTargetCountAreExclusive) {
  std::string text = with(kBase, "[resolution]", "target_count = 1000");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find("resolution.target_count"), npos) << msg;
  EXPECT_NE(msg.find("not both"), npos) << msg;
  EXPECT_NE(msg.find(at_line(line_of(text, "target_count"))), npos) << msg;

  msg = load_error(replaced(kBase, "spacing = 0.02", ""));
  EXPECT_NE(msg.find("resolution.spacing' is required"), npos) << msg;
}

TEST(SceneConfig, DtAutoOrNumber) {
  std::string msg = load_error(replaced(kBase, "dt = \"auto\"", "dt = \"fast\""));
  EXPECT_NE(msg.find("key 'time.dt': 'fast' is neither"), npos) << msg;
  msg = load_error(replaced(kBase, "dt = \"auto\"", "dt = true"));
  EXPECT_NE(msg.find("key 'time.dt': expected a step in seconds or \"auto\", got boolean"), npos) << msg;
  SceneConfig sc = load_scene_from_string(replaced(kBase, "dt = \"auto\"", "dt = 1e-4"), kFile);
  EXPECT_DOUBLE_EQ(sc.dt, 1e-4);
  msg = load_error(replaced(kBase, "end = 0.5", "end = 1e-5"));
  EXPECT_NE(msg.find("key 'time.end'"), npos) << msg;
}

TEST(SceneConfig, PerformanceKeys) {
  EXPECT_EQ(load_scene_from_string(kBase, kFile).lanes_per_particle, 0);  // "auto" by default
  SceneConfig sc = load_scene_from_string(kBase, kFile, {"performance.lanes_per_particle=\"auto\"",
                                                         "performance.cells_per_h=2"});
  EXPECT_EQ(sc.lanes_per_particle, 0);  // auto
  EXPECT_EQ(sc.cells_per_h, 2);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.lanes_per_particle=8"}).lanes_per_particle, 8);
  std::string msg = load_error(kBase, {"performance.lanes_per_particle=3"});
  EXPECT_NE(msg.find("performance.lanes_per_particle"), npos) << msg;
  EXPECT_NE(msg.find("not 3"), npos) << msg;
  msg = load_error(kBase, {"performance.lanes_per_particle=\"many\""});
  EXPECT_NE(msg.find("\"auto\" or one of 1, 2, 4, 8, 16, 32, not \"many\""), npos) << msg;
  msg = load_error(kBase, {"performance.cells_per_h=4"});
  EXPECT_NE(msg.find("performance.cells_per_h"), npos) << msg;
  // cells_per_h: 2 by default, on either backend; a number is kept.
  EXPECT_EQ(load_scene_from_string(kBase, kFile).cells_per_h, 2);
  EXPECT_EQ(load_scene_from_string(kBase, kFile).resolved_for(false).cells_per_h, 2);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.cells_per_h=1"}).resolved_for(true).cells_per_h, 1);
  EXPECT_TRUE(load_scene_from_string(kBase, kFile).fuse_integrate);
  EXPECT_FALSE(load_scene_from_string(kBase, kFile, {"performance.fuse_integrate=false"}).fuse_integrate);
  msg = load_error(kBase, {"performance.fuse_integrate=\"yes\""});
  EXPECT_NE(msg.find("performance.fuse_integrate"), npos) << msg;
  EXPECT_EQ(load_scene_from_string(kBase, kFile).heavy_lanes, 0);  // off until timed on a GPU
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.heavy_lanes=16"}).heavy_lanes, 16);
  msg = load_error(kBase, {"performance.heavy_lanes=12"});
  EXPECT_NE(msg.find("performance.heavy_lanes"), npos) << msg;
  EXPECT_NE(msg.find("one of"), npos) << msg;
  msg = load_error(kBase, {"performance.heavy_lanes=64"});
  EXPECT_NE(msg.find("performance.heavy_lanes"), npos) << msg;
  // sort and cuda_graphs: "auto" by default (-1), resolved per backend by the world
  // (counting sort and graphs on the CUDA backend, measured faster on an H200; radix and no
  // graphs on the CPU backend); explicit values are kept as given.
  EXPECT_EQ(load_scene_from_string(kBase, kFile).counting_sort, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.sort=\"auto\""}).counting_sort, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.sort=\"counting\""}).counting_sort, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.sort=\"radix\""}).counting_sort, 0);
  msg = load_error(kBase, {"performance.sort=\"bitonic\""});
  EXPECT_NE(msg.find("performance.sort"), npos) << msg;
  EXPECT_NE(msg.find("counting"), npos) << msg;
  EXPECT_EQ(load_scene_from_string(kBase, kFile).cuda_graphs, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.cuda_graphs=\"auto\""}).cuda_graphs, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.cuda_graphs=true"}).cuda_graphs, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.cuda_graphs=false"}).cuda_graphs, 0);
  msg = load_error(kBase, {"performance.cuda_graphs=\"yes\""});
  EXPECT_NE(msg.find("performance.cuda_graphs"), npos) << msg;
  EXPECT_NE(msg.find("\"auto\""), npos) << msg;
  {
    const SceneConfig d = load_scene_from_string(kBase, kFile);
    const SceneConfig cuda = d.resolved_for(true), cpu = d.resolved_for(false);
    EXPECT_EQ(cuda.counting_sort, 1);
    EXPECT_EQ(cuda.cuda_graphs, 1);
    EXPECT_EQ(cpu.counting_sort, 0);
    EXPECT_EQ(cpu.cuda_graphs, 0);
    SceneConfig set = load_scene_from_string(kBase, kFile, {"performance.sort=\"radix\"", "performance.cuda_graphs=false"});
    EXPECT_EQ(set.resolved_for(true).counting_sort, 0);
    EXPECT_EQ(set.resolved_for(true).cuda_graphs, 0);
  }
  msg = load_error(kBase, {"performance.cuda_graphs=2"});
  EXPECT_NE(msg.find("performance.cuda_graphs"), npos) << msg;
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.neighbor_list=48"}).neighbor_list, 48);
  msg = load_error(kBase, {"performance.neighbor_list=4"});
  EXPECT_NE(msg.find("key 'performance.neighbor_list'"), npos) << msg;
  EXPECT_NE(msg.find("at least 8 slots"), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=5000"});
  EXPECT_NE(msg.find("performance.neighbor_list"), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=true"});
  EXPECT_NE(msg.find("performance.neighbor_list"), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=\"many\""});
  EXPECT_NE(msg.find("key 'performance.neighbor_list'"), npos) << msg;
  EXPECT_NE(msg.find("row_bits"), npos) << msg;  // the message lists the choices
  EXPECT_NE(msg.find("\"auto\""), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=1"});  // cells of h
  EXPECT_NE(msg.find("cells_per_h"), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=2",
                           "adaptivity.enabled=true"});
  EXPECT_NE(msg.find("single-scale"), npos) << msg;
  const SceneConfig rb =
      load_scene_from_string(kBase, kFile, {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=2"});
  EXPECT_TRUE(rb.neighbor_row_bits());
  EXPECT_EQ(rb.neighbor_list_slots(false), 0);  // no slots: the bits instead
  EXPECT_EQ(rb.neighbor_list_slots(true), 0);
  msg = load_error(kBase, {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=2",
                           "performance.lanes_per_particle=4"});
  EXPECT_NE(msg.find("key 'performance.neighbor_list'"), npos) << msg;
  EXPECT_NE(msg.find("lanes_per_particle"), npos) << msg;
  msg = load_error(kBase, {"performance.neighbor_list=\"row_bits\"", "performance.cells_per_h=2",
                           "performance.staged_search=true"});
  EXPECT_NE(msg.find("staged_search"), npos) << msg;
  const SceneConfig off = load_scene_from_string(kBase, kFile, {"performance.neighbor_list=0"});
  EXPECT_EQ(off.neighbor_list_slots(false), 0);
  EXPECT_EQ(off.neighbor_list_slots(true), 0);
  const SceneConfig aut = load_scene_from_string(kBase, kFile, {"performance.neighbor_list=\"auto\""});
  EXPECT_EQ(aut.neighbor_list, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.neighbor_list=48"}).neighbor_list_slots(true), 48);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.neighbor_list=48"}).neighbor_list_slots(true, false, 8, 1 << 20),
            48);  // given slots are kept at any lanes and capacity
  // "auto" serves any lanes (64 slots, at most 32 lanes).
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.lanes_per_particle=32"}).neighbor_list, -1);
  // A particle's lanes share its slots: fewer slots than lanes would never be read.
  msg = load_error(kBase, {"performance.lanes_per_particle=16", "performance.neighbor_list=8"});
  EXPECT_NE(msg.find("key 'performance.neighbor_list'"), npos) << msg;
  EXPECT_NE(msg.find("at least 16 slots"), npos) << msg;
  msg = load_error(kBase, {"performance.heavy_lanes=32", "performance.neighbor_list=16"});
  EXPECT_NE(msg.find("at least 32 slots"), npos) << msg;
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.lanes_per_particle=16", "performance.neighbor_list=16"})
                .neighbor_list,
            16);
  // staged_search: off by default, one thread per particle (explicit lanes > 1 refused).
  EXPECT_FALSE(load_scene_from_string(kBase, kFile).staged_search);
  EXPECT_TRUE(load_scene_from_string(kBase, kFile, {"performance.staged_search=true"}).staged_search);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.staged_capacity=1024"}).staged_capacity, 1024);
  msg = load_error(kBase, {"performance.staged_search=true", "performance.lanes_per_particle=4"});
  EXPECT_NE(msg.find("key 'performance.staged_search'"), npos) << msg;
  EXPECT_NE(msg.find("lanes_per_particle = 1"), npos) << msg;
  msg = load_error(kBase, {"performance.staged_search=\"yes\""});
  EXPECT_NE(msg.find("key 'performance.staged_search'"), npos) << msg;
  msg = load_error(kBase, {"performance.staged_capacity=100000"});
  EXPECT_NE(msg.find("performance.staged_capacity"), npos) << msg;
  // boundary_skip on by default; boundary_cells_per_h 1 or 2.
  EXPECT_TRUE(load_scene_from_string(kBase, kFile).boundary_skip);
  EXPECT_FALSE(load_scene_from_string(kBase, kFile, {"performance.boundary_skip=false"}).boundary_skip);
  EXPECT_EQ(load_scene_from_string(kBase, kFile).boundary_cells_per_h, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.boundary_cells_per_h=2"}).boundary_cells_per_h, 2);
  msg = load_error(kBase, {"performance.boundary_cells_per_h=3"});
  EXPECT_NE(msg.find("performance.boundary_cells_per_h"), npos) << msg;
  msg = load_error(kBase, {"performance.boundary_skip=2"});
  EXPECT_NE(msg.find("performance.boundary_skip"), npos) << msg;
  // team_order: "auto" (-1) by default, "forward" 0, "last_first" 1.
  EXPECT_EQ(load_scene_from_string(kBase, kFile).team_order, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_order=\"forward\""}).team_order, 0);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_order=\"last_first\""}).team_order, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_order=\"auto\""}).team_order, -1);
  msg = load_error(kBase, {"performance.team_order=\"backward\""});
  EXPECT_NE(msg.find("performance.team_order"), npos) << msg;
  EXPECT_NE(msg.find("last_first"), npos) << msg;
  // team_groups: "auto" (-1) by default, "none" 0, "walls" 1, "neighbors" 2;
  // group_min_neighbors 24. "auto" is "walls" for single-scale CUDA worlds of at least
  // 100,000 particles, "none" otherwise; explicit settings stay.
  EXPECT_EQ(load_scene_from_string(kBase, kFile).team_groups, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_groups=\"auto\""}).team_groups, -1);
  // lanes_per_particle "auto" (an H100: 132 SMs of 2048 resident threads)
  const int64_t h100 = 132 * 2048;
  EXPECT_EQ(SceneConfig::auto_lanes(38474, h100, true), 8);    // split_merge with rows
  EXPECT_EQ(SceneConfig::auto_lanes(38474, h100, false), 4);   // two scales, candidates
  EXPECT_EQ(SceneConfig::auto_lanes(32768, h100, false), 4);   // low_res
  EXPECT_EQ(SceneConfig::auto_lanes(90000, h100, true), 4);
  EXPECT_EQ(SceneConfig::auto_lanes(274625, h100, false), 1);  // high_res
  EXPECT_EQ(SceneConfig::auto_lanes(38474, 0, true), 1);       // the CPU backend
  EXPECT_EQ(SceneConfig::auto_team_groups(-1, true, false, 274625), 1);
  EXPECT_EQ(SceneConfig::auto_team_groups(-1, true, false, 99999), 0);
  EXPECT_EQ(SceneConfig::auto_team_groups(-1, true, true, 274625), 0);
  // neighbor_list "auto" gives the row bits on CUDA, single-scale, one lane, no staging.
  const int rbits = SceneConfig::kNeighborRowBits;
  EXPECT_TRUE(SceneConfig::auto_row_bits(-1, true, false, false, 2, 0, 1));
  EXPECT_TRUE(SceneConfig::auto_row_bits(-1, true, false, false, 2, 1, 4));
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, false, false, 2, 0, 4));  // auto lanes choose 4
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, false, false, 2, 2, 1));
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, false, false, false, 2, 0, 1));  // CPU: 64 slots
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, true, false, 2, 0, 1));    // adaptive
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, false, true, 2, 0, 1));    // staged search
  EXPECT_FALSE(SceneConfig::auto_row_bits(48, true, false, false, 2, 0, 1));   // slots given
  EXPECT_FALSE(SceneConfig::auto_row_bits(0, true, false, false, 2, 0, 1));    // off
  EXPECT_TRUE(SceneConfig::auto_row_bits(rbits, false, false, false, 2, 0, 4));   // asked for
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, false, false, 1, 0, 1));  // cells of h: the bits rarely fit
  EXPECT_FALSE(SceneConfig::auto_row_bits(-1, true, false, false, 3, 0, 1));  // cells of h / 3: 7 x 7 rows
  EXPECT_EQ(SceneConfig::auto_team_groups(-1, false, false, 274625), 0);
  EXPECT_EQ(SceneConfig::auto_team_groups(0, true, false, 274625), 0);
  EXPECT_EQ(SceneConfig::auto_team_groups(2, false, true, 10), 2);
  EXPECT_EQ(load_scene_from_string(kBase, kFile).group_min_neighbors, 24);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_groups=\"walls\""}).team_groups, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_groups=\"neighbors\""}).team_groups, 2);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.team_groups=\"none\""}).team_groups, 0);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.group_min_neighbors=12"}).group_min_neighbors, 12);
  msg = load_error(kBase, {"performance.team_groups=\"cells\""});
  EXPECT_NE(msg.find("performance.team_groups"), npos) << msg;
  msg = load_error(kBase, {"performance.group_min_neighbors=-1"});
  EXPECT_NE(msg.find("performance.group_min_neighbors"), npos) << msg;
  // lane_split: "auto" (-1) by default, which resolves to "rows" (1) on the CUDA backend and
  // "candidates" (0) on the CPU; "rows" and "candidates" are kept; anything else names them.
  EXPECT_EQ(load_scene_from_string(kBase, kFile).lane_split_rows, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.lane_split=\"auto\""}).lane_split_rows, -1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile).resolved_for(true).lane_split_rows, 1);
  EXPECT_EQ(load_scene_from_string(kBase, kFile).resolved_for(false).lane_split_rows, 0);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"performance.lane_split=\"rows\""}).resolved_for(false).lane_split_rows, 1);
  EXPECT_EQ(
      load_scene_from_string(kBase, kFile, {"performance.lane_split=\"candidates\""}).resolved_for(true).lane_split_rows,
      0);
  msg = load_error(kBase, {"performance.lane_split=\"cells\""});
  EXPECT_NE(msg.find("performance.lane_split"), npos) << msg;
  EXPECT_NE(msg.find("rows"), npos) << msg;
  msg = load_error(kBase + "\n[output]\nbackground_writes = 1\n");
  EXPECT_NE(msg.find("output.background_writes"), npos) << msg;
  EXPECT_FALSE(load_scene_from_string(kBase, kFile, {"output.background_writes=false"}).background_writes);
}

TEST(SceneConfig, KernelKeys) {
  EXPECT_EQ(load_scene_from_string(kBase, kFile).density_kernel, int(kDensitySpiky));  // Eq. 6, spiky
  SceneConfig sc = load_scene_from_string(kBase, kFile, {"physics.density_kernel=\"cubic_spline\"",
                                                         "physics.mixed_kernel=\"larger_support\""});
  EXPECT_EQ(sc.density_kernel, kDensityCubic | kMixedLargerSupport);
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"physics.density_kernel=\"poly6\""}).density_kernel,
            int(kDensityPoly6));
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"physics.mixed_kernel=\"average\""}).density_kernel,
            int(kDensitySpiky));
  EXPECT_EQ(load_scene_from_string(kBase, kFile, {"physics.density_kernel=\"cubic_spline\"",
                                                   "physics.mixed_kernel=\"gather\""})
                .density_kernel,
            kDensityCubic | kMixedGather);
  std::string msg = load_error(kBase, {"physics.mixed_kernel=\"max\""});
  EXPECT_NE(msg.find("physics.mixed_kernel"), npos) << msg;
  EXPECT_NE(msg.find("larger_support"), npos) << msg;
  EXPECT_NE(msg.find("gather"), npos) << msg;
  // adaptivity.split_wall_margin: a fraction of dx in [0, 1]
  EXPECT_DOUBLE_EQ(load_scene_from_string(kBase, kFile).adaptivity.split_wall_margin, 0.25);
  msg = load_error(kBase, {"adaptivity.split_wall_margin=1.5"});
  EXPECT_NE(msg.find("adaptivity.split_wall_margin"), npos) << msg;
  // adaptivity.split_clearance: the same range, off by default
  EXPECT_DOUBLE_EQ(load_scene_from_string(kBase, kFile).adaptivity.split_clearance, 0.0);
  msg = load_error(kBase, {"adaptivity.split_clearance=-0.1"});
  EXPECT_NE(msg.find("adaptivity.split_clearance"), npos) << msg;
  msg = load_error(kBase, {"physics.density_kernel=\"cubic\""});
  EXPECT_NE(msg.find("cubic_spline"), npos) << msg;
}

TEST(SceneConfig, DtAboveCflBound) {
  std::string text = replaced(kBase, "dt = \"auto\"", "dt = 0.002");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "dt = 0.002"))), npos) << msg;
  EXPECT_NE(msg.find("key 'time.dt': dt = 0.002 s exceeds the acoustic CFL bound "
                     "cfl_number*h_min/c0 = 0.4*0.04/20 = 0.0008 s; lower time.dt"),
            npos)
      << msg;
}

TEST(SceneConfig, GeometryErrors) {
  // Fluid sticking out of the tank.
  std::string text = replaced(kBase, "max = [0.4, 0.6, 0.5]", "max = [0.4, 1.2, 0.5]");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "max = [0.4, 1.2"))), npos) << msg;
  EXPECT_NE(msg.find("key 'fluid[0].max'"), npos) << msg;
  EXPECT_NE(msg.find("outside the domain"), npos) << msg;

  // Inverted block.
  msg = load_error(replaced(kBase, "max = [0.4, 0.6, 0.5]", "max = [0.4, 0.0, 0.5]"));
  EXPECT_NE(msg.find("key 'fluid[0].max'"), npos) << msg;

  // Inverted domain.
  msg = load_error(replaced(kBase, "max = [1.0, 1.0, 0.5]", "max = [1.0, -1.0, 0.5]"));
  EXPECT_NE(msg.find("key 'domain.max'"), npos) << msg;

  // Obstacle outside the tank.
  msg = load_error(kBase + "\n[[obstacle]]\nname = \"lid\"\nmin = [0.5, 0.9, 0]\nmax = [0.6, 1.1, 0.1]\n");
  EXPECT_NE(msg.find("key 'obstacle[0].max'"), npos) << msg;

  // Spacing no smaller than the tank, and blocks too thin for a single particle.
  msg = load_error(replaced(kBase, "spacing = 0.02", "spacing = 0.5"));
  EXPECT_NE(msg.find("key 'resolution.spacing'"), npos) << msg;
  EXPECT_NE(msg.find("smallest domain extent"), npos) << msg;
  msg = load_error(replaced(kBase, "spacing = 0.02", "spacing = 0.45"));
  EXPECT_NE(msg.find("fluid blocks hold no particle at spacing 0.45"), npos) << msg;
  msg = load_error(replaced(kBase, "spacing = 0.02", "spacing = 0.0001"));
  EXPECT_NE(msg.find("1000 million"), npos) << msg;
}

TEST(SceneConfig, ObstacleOverlappingFluidNamesBoth) {
  std::string text = kBase + "\n[[obstacle]]\nname = \"block\"\nmin = [0.3, 0, 0]\nmax = [0.5, 0.2, 0.5]\n";
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "[[fluid]]"))), npos) << msg;
  EXPECT_NE(msg.find("fluid block 'water' overlaps obstacle 'block'"), npos) << msg;
  EXPECT_NE(msg.find("obstacle[0] at " + at_line(line_of(text, "[[obstacle]]"))), npos) << msg;

  // Touching faces is not an overlap.
  EXPECT_NO_THROW(load_scene_from_string(replaced(text, "min = [0.3, 0, 0]", "min = [0.4, 0, 0]"), kFile));
}

TEST(SceneConfig, ProbeAndObstacleNames) {
  std::string ob = "\n[[obstacle]]\nname = \"post\"\nmin = [0.8, 0, 0]\nmax = [0.9, 0.2, 0.1]\n";
  std::string msg = load_error(kBase + ob + ob);
  EXPECT_NE(msg.find("key 'obstacle[1].name': obstacle name 'post' is already used by obstacle[0]"), npos) << msg;
  msg = load_error(kBase + ob + "\n[[probe]]\nname = \"f\"\ntype = \"force\"\nobstacle = \"psot\"\n");
  EXPECT_NE(msg.find("key 'probe[0].obstacle': no obstacle is named 'psot' (did you mean 'post'?)"), npos) << msg;
  msg = load_error(kBase + "\n[[probe]]\nname = \"2fast\"\n");
  EXPECT_NE(msg.find("key 'probe[0].name'"), npos) << msg;
  msg = load_error(kBase + "\n[[probe]]\nname = \"a\"\n\n[[probe]]\nname = \"a\"\n");
  EXPECT_NE(msg.find("key 'probe[1].name'"), npos) << msg;
}

TEST(SceneConfig, CameraKeysMustIncrease) {
  std::string text = kBase + "\n[[camera.key]]\ntime = 1\neye = [1, 1, 1]\ntarget = [0, 0, 0]\n" +
                     "\n[[camera.key]]\ntime = 0.5\neye = [1, 1, 1]\ntarget = [0, 0, 0]\n";
  std::string msg = load_error(text);
  EXPECT_NE(msg.find("key 'camera.key[1].time'"), npos) << msg;
  EXPECT_NE(msg.find(at_line(line_of(text, "time = 0.5"))), npos) << msg;
}

TEST(SceneConfig, TomlSyntaxErrorHasPosition) {
  std::string text = with(kBase, "[physics]", "rho0 = = 3");
  std::string msg = load_error(text);
  EXPECT_NE(msg.find(at_line(line_of(text, "rho0 = = 3"))), npos) << msg;
  EXPECT_NE(msg.find("TOML syntax error"), npos) << msg;
}

TEST(SceneConfig, MissingFile) {
  std::string msg = error_of([] { load_scene("/nonexistent/dir/scene.toml"); });
  EXPECT_NE(msg.find("cannot open scene file '/nonexistent/dir/scene.toml': "), npos) << msg;
  EXPECT_NE(msg.find("No such file"), npos) << msg;
  msg = error_of([] { load_scene(std::filesystem::temp_directory_path().string()); });
  EXPECT_NE(msg.find("cannot open scene file"), npos) << msg;
}

// --- overrides ------------------------------------------------------------------------------

TEST(Overrides, ChangeValuesAndCreateTables) {
  SceneConfig sc = load_scene_from_string(
      kBase, kFile,
      {"physics.rho0=998", "physics.sound_speed = 30", "fluid[0].velocity=[1, 0, 0]", "scene.name=bare_word",
       "strategies.neighbors.kind=grid", "strategies.neighbors.cell=1.5"});
  EXPECT_DOUBLE_EQ(sc.rho0, 998.0);
  EXPECT_DOUBLE_EQ(sc.sound_speed, 30.0);
  EXPECT_DOUBLE_EQ(sc.fluids[0].velocity[0], 1.0);
  EXPECT_EQ(sc.name, "bare_word");
  EXPECT_EQ(sc.root.table("physics").loc("rho0").str(), "--set physics.rho0=998");

  Params nb = sc.root.table("strategies").table("neighbors");
  EXPECT_EQ(nb.get_string("kind"), "grid");
  EXPECT_DOUBLE_EQ(nb.get_double("cell"), 1.5);
  EXPECT_NO_THROW(sc.root.finish());
}

TEST(Overrides, LaterOverrideWinsAndErrorsPointAtIt) {
  SceneConfig sc = load_scene_from_string(kBase, kFile, {"time.end=2", "time.end=3"});
  EXPECT_DOUBLE_EQ(sc.end_time, 3.0);
  std::string msg = load_error(kBase, {"physics.gamma=20"});
  EXPECT_NE(msg.find("--set physics.gamma=20: key 'physics.gamma': 20 is out of range [1, 10]"), npos) << msg;
  msg = finish_error(kBase, {"physics.rho00=3"});
  EXPECT_NE(msg.find("--set physics.rho00=3: unknown key 'physics.rho00' (did you mean 'rho0'?)"), npos) << msg;
}

TEST(Overrides, BadSyntaxIsRejected) {
  for (const char* bad : {"physics.rho0", "=5", " = 5", "physics..rho0=5", "physics.rho0=", "physics.rho0=[1, 2",
                          "physics.rho0=\"open", "fluid[3].min=[0,0,0]", "domain.min.x=1", "physics=3", "time end=1",
                          "fluid[x].min=1"}) {
    std::string msg = load_error(kBase, {bad});
    EXPECT_NE(msg.find(std::string("--set '") + bad + "'"), npos) << bad << " -> " << msg;
  }
}

// --- Params directly ---------------------------------------------------------------------------

bool same_tree(const ParamNode& a, const ParamNode& b) {
  if (a.value.index() != b.value.index()) return false;
  if (auto* t = std::get_if<ParamTable>(&a.value)) {
    const auto& u = std::get<ParamTable>(b.value);
    if (t->size() != u.size()) return false;
    for (const auto& [k, v] : *t) {
      auto it = u.find(k);
      if (it == u.end() || !same_tree(*v, *it->second)) return false;
    }
    return true;
  }
  if (auto* arr = std::get_if<ParamArray>(&a.value)) {
    const auto& brr = std::get<ParamArray>(b.value);
    if (arr->size() != brr.size()) return false;
    for (size_t i = 0; i < arr->size(); ++i)
      if (!same_tree(*(*arr)[i], *brr[i])) return false;
    return true;
  }
  if (auto* d = std::get_if<double>(&a.value)) {
    double e = std::get<double>(b.value);
    return (std::isnan(*d) && std::isnan(e)) || (*d == e && std::signbit(*d) == std::signbit(e));
  }
  return a.value == b.value;
}

TEST(Params, ToTomlRoundTrips) {
  const std::string text = R"(title = "quote \" backslash \\ tab	newline\n unicode é"
one = 1.0
third = 0.3333333333333333
tiny = 1e-300
big = 1.7976931348623157e308
neg_zero = -0.0
inf = -inf
nan = nan
int = -9223372036854775808
flag = false
empty = []
nested = [[1, 2], ["a"], []]
inline = [{ a = 1 }, { b = { c = "d" } }]
"key with spaces" = 1
"dotted.key" = 2

[a.b]
x = [0.1, 0.2, 0.30000000000000004]

[a]
y = 3

[empty_table]

[[fluid]]
name = "one"
[fluid.sub]
z = 1
[[fluid.sub.deep]]
w = 2

[[fluid]]
name = "two"
)";
  auto tree = parse_toml(text, "round.toml");
  std::string out = to_toml(*tree);
  auto again = parse_toml(out, "again.toml");
  EXPECT_TRUE(same_tree(*tree, *again)) << out;
  EXPECT_EQ(to_toml(*again), out);
}

TEST(Params, ResolvedSceneRoundTrips) {
  SceneConfig sc = load_scene_from_string(kBase, kFile, {"strategies.x.y=1", "physics.rho0=999.5"});
  auto again = parse_toml(to_toml(*sc.root.node()), "resolved.toml");
  EXPECT_TRUE(same_tree(*sc.root.node(), *again)) << to_toml(*sc.root.node());
  SceneConfig sc2 = scene_from_params(Params(again, "", "resolved.toml"));
  EXPECT_DOUBLE_EQ(sc2.rho0, 999.5);
  EXPECT_DOUBLE_EQ(sc2.dt, sc.dt);
}

TEST(Params, GettersAndLocations) {
  auto root = parse_toml("a = 1\n[t]\nb = \"x\"\nv = [1, 2.5]\nlist = [\"p\", \"q\"]\n", "f.toml");
  Params p(root, "", "f.toml");
  EXPECT_TRUE(p.has("a"));
  EXPECT_FALSE(p.has("zz"));
  EXPECT_EQ(p.get_int("a"), 1);
  EXPECT_EQ(p.get_int("zz", 7), 7);
  EXPECT_FALSE(p.has("zz"));  // asking for a default does not create the key
  EXPECT_EQ(p.loc("a").str(), "f.toml:1:1");
  Params t = p.table("t");
  EXPECT_EQ(t.path(), "t");
  EXPECT_EQ(t.key_path("b"), "t.b");
  EXPECT_EQ(t.keys(), (std::vector<std::string>{"b", "list", "v"}));
  EXPECT_EQ(t.get_vec("v", 2), (std::vector<double>{1.0, 2.5}));
  EXPECT_EQ(t.get_string_list("list"), (std::vector<std::string>{"p", "q"}));
  EXPECT_NE(error_of([&] { t.get_int("b"); }).find("f.toml:3:1: key 't.b': expected an integer, got string"), npos);
  EXPECT_NE(error_of([&] { t.get_vec("v", 3); }).find("expected a [x, y, z] array, got 2 elements"), npos);
  EXPECT_NE(error_of([&] { p.get_bool("nope"); }).find("f.toml: key 'nope' is required"), npos);
  EXPECT_NE(error_of([&] { p.table("a"); }).find("key 'a': expected a table, got integer"), npos);
  EXPECT_TRUE(p.table_array("none").empty());
  EXPECT_NO_THROW(p.finish());
  EXPECT_EQ(to_toml(*root).find("zz"), npos);  // remembered names are not written out
}

TEST(Params, ClosestName) {
  std::vector<std::string> names{"rho0", "gamma", "viscosity", "sound_speed", "B"};
  EXPECT_EQ(closest_name("rho00", names), "rho0");
  EXPECT_EQ(closest_name("Gama", names), "gamma");
  EXPECT_EQ(closest_name("viscocity", names), "viscosity");
  EXPECT_EQ(closest_name("soundspeed", names), "sound_speed");
  EXPECT_EQ(closest_name("temperature", names), "");
  EXPECT_EQ(closest_name("b", names), "B");
  EXPECT_EQ(closest_name("xy", names), "");
  EXPECT_EQ(closest_name("anything", {}), "");
}

TEST(Params, SourceLocStr) {
  EXPECT_EQ((SourceLoc{"a.toml", 3, 7}).str(), "a.toml:3:7");
  EXPECT_EQ((SourceLoc{"a.toml", 0, 0}).str(), "a.toml");
}

// toml++ 3.3 has undefined behaviour on non-ASCII text between tokens (fuzz finding):
// such text is refused with its place; non-ASCII inside strings and comments still loads.
TEST(SceneConfig, NonAsciiOutsideStringsIsRefusedWithItsPlace) {
  auto with = [](const std::string& from, const std::string& to) {
    std::string t = kBase;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  std::string e = load_error(with("spacing = 0.02", "spacing = 0.02 \xc3\xa9"));
  EXPECT_NE(e.find(std::string(kFile) + ":9:"), npos) << e;
  EXPECT_NE(e.find("non-ASCII character outside a string or comment"), npos) << e;
  // Fifth finding: a quote after a number's dot opens no string (it is no dotted key).
  std::string e5 = load_error(with("spacing = 0.02", "spacing = 0.\"x`\xef\xb9\xbf"));
  EXPECT_NE(e5.find("non-ASCII character outside a string or comment"), npos) << e5;
  std::string e2 = error_of([&] { load_scene_from_string(kBase, kFile, {"resolution.spacing=0.02 \xe3\x80\x81"}); });
  EXPECT_NE(e2.find("--set"), npos) << e2;
  std::string ok = with("name = \"tank\"", "name = \"caf\xc3\xa9 \\\" \xe3\x80\x81\" # caf\xc3\xa9 \xe3\x80\x81");
  SceneConfig sc = load_scene_from_string(ok, kFile);
  EXPECT_EQ(sc.name, "caf\xc3\xa9 \" \xe3\x80\x81");
}

// Third toml++ 3.3 fuzz finding: a backslash followed (spaces aside) by a non-ASCII
// character inside a basic string. It is refused with its place, in single-line and
// multi-line strings and in --set; escaped backslashes before non-ASCII text still load.
TEST(SceneConfig, BackslashBeforeNonAsciiInsideAStringIsRefusedWithItsPlace) {
  auto with = [](const std::string& from, const std::string& to) {
    std::string t = kBase;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  const std::string bom = "\xef\xbb\xbf";
  for (const std::string& bad : std::vector<std::string>{"name = \"tank \\\\\\" + bom + "\"",
                                 "name = \"\"\"1, 0 \\\\\\\\\\\\\\" + bom + "li\"\"\"",
                                 "name = \"\"\"a \\  \xc3\xa9\"\"\""}) {
    std::string e = load_error(with("name = \"tank\"", bad));
    EXPECT_NE(e.find(std::string(kFile) + ":"), npos) << e;
    EXPECT_NE(e.find("backslash followed by a non-ASCII character"), npos) << bad << " -> " << e;
  }
  // Fourth finding: a line-ending backslash, then a line that starts with a non-ASCII
  // character (valid TOML that toml++ 3.3 cannot read safely): refused with its place.
  std::string e3 = load_error(with("name = \"tank\"", "name = \"\"\"a \\\n  \xef\xba\xbf b\"\"\""));
  EXPECT_NE(e3.find(std::string(kFile) + ":"), npos) << e3;
  EXPECT_NE(e3.find("line-ending backslash"), npos) << e3;
  SceneConfig sc2 = load_scene_from_string(with("name = \"tank\"", "name = \"\"\"a \\\n  b\xc3\xa9\"\"\""), kFile);
  EXPECT_EQ(sc2.name, "a b\xc3\xa9");
  std::string e2 = error_of([&] { load_scene_from_string(kBase, kFile, {"name=\"a \\" + bom + "\""}); });
  EXPECT_NE(e2.find("--set"), npos) << e2;
  EXPECT_NE(e2.find("backslash followed by a non-ASCII character"), npos) << e2;
  SceneConfig sc = load_scene_from_string(with("name = \"tank\"", "name = \"a\\\\\xc3\xa9\""), kFile);
  EXPECT_EQ(sc.name, "a\\\xc3\xa9");
}

}  // namespace
}  // namespace sph
