// Reliability (issue 9): guards trip on constructed blow-ups with exit code 3, a message
// naming the particle and quantity, and failure.h5; a resumed run is bit-identical to an
// uninterrupted one on the CPU; Ctrl-C leaves a resumable checkpoint; SIGKILL at a random
// moment leaves every frame readable and fluid.xdmf valid; malformed scenes fail with
// file, line and key (exit code 2 through the program).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <hdf5.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/base/error.h"
#include "core/config/scene.h"
#include "core/io/output.h"
#include "tests/run_shell.h"

extern char** environ;

namespace {
namespace fs = std::filesystem;

using spindrift_test::Result;
using spindrift_test::run;
using spindrift_test::run_shell;
std::string src(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }
const std::string kDam = src("scenes/tests/dam_break_small.toml");
std::string tmp(const std::string& name) {
  auto p = fs::temp_directory_path() / ("spindrift_rel_" + name);
  fs::remove_all(p);
  return p.string();
}
std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// Starts the program without a shell so that signals reach it directly.
pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  std::vector<char*> argv;
  std::string bin = SPINDRIFT_BIN;
  argv.push_back(bin.data());
  std::vector<std::string> a = args;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  int rc = posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}
int wait_code(pid_t pid) {
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}
bool wait_for_file(const std::string& path, double seconds) {
  auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(path)) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > seconds) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

// Every frame on disk opens and has consistent arrays; fluid.xdmf is complete and lists
// only frames that exist. Returns the number of frames. After a SIGKILL (killed), the
// frame being written may remain as NNNNNN.h5.tmp, which is no frame; otherwise nothing
// but frames may be there.
size_t check_output_intact(const std::string& out, bool killed = false) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(out + "/frames")) {
    const std::string name = e.path().filename().string();
    const bool partial = name.size() == 13 && name.substr(6) == ".h5.tmp";
    if (killed && partial) continue;
    EXPECT_EQ(e.path().extension(), ".h5") << "stray file in frames/: " << name;  // no .tmp left over
    if (e.path().extension() != ".h5") continue;
    sph::FrameSnapshot f;
    EXPECT_NO_THROW(f = sph::read_frame(e.path().string())) << name;
    EXPECT_GT(f.count(), 0u) << name;
    EXPECT_EQ(f.position.size(), 3 * f.count());
    ++n;
  }
  std::string xml = slurp(out + "/fluid.xdmf");
  EXPECT_NE(xml.find("<Xdmf"), std::string::npos);
  EXPECT_NE(xml.find("</Xdmf>\n"), std::string::npos) << "fluid.xdmf is truncated";
  size_t listed = 0;
  for (size_t p = xml.find("frames/"); p != std::string::npos; p = xml.find("frames/", p + 1)) {
    std::string rel = xml.substr(p, 16);  // frames/NNNNNN.h5
    EXPECT_TRUE(fs::exists(out + "/" + rel)) << "fluid.xdmf lists missing " << rel;
    ++listed;
  }
  EXPECT_GT(listed, 0u);
  return n;
}

template <class T>
bool same(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
void expect_frames_identical(const std::string& a, const std::string& b, const std::string& what) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(a + "/frames")) {
    const std::string name = e.path().filename().string();
    ASSERT_TRUE(fs::exists(b + "/frames/" + name)) << what << ": " << name << " missing";
    auto fa = sph::read_frame(e.path().string()), fb = sph::read_frame(b + "/frames/" + name);
    EXPECT_EQ(fa.time, fb.time) << what << " " << name;
    EXPECT_EQ(fa.step, fb.step) << what << " " << name;
    EXPECT_TRUE(same(fa.id, fb.id)) << what << " " << name << ": ids differ";
    EXPECT_TRUE(same(fa.position, fb.position)) << what << " " << name << ": positions differ";
    EXPECT_TRUE(same(fa.velocity, fb.velocity)) << what << " " << name << ": velocities differ";
    EXPECT_TRUE(same(fa.density, fb.density)) << what << " " << name;
    EXPECT_TRUE(same(fa.pressure, fb.pressure)) << what << " " << name;
    EXPECT_TRUE(same(fa.mass, fb.mass)) << what << " " << name;
    EXPECT_TRUE(same(fa.h, fb.h)) << what << " " << name;
    EXPECT_TRUE(same(fa.level, fb.level)) << what << " " << name;
    EXPECT_TRUE(same(fa.state, fb.state)) << what << " " << name;
    EXPECT_TRUE(same(fa.blend, fb.blend)) << what << " " << name;
    ++n;
  }
  EXPECT_GT(n, 3u);
  EXPECT_EQ(slurp(a + "/probes.csv"), slurp(b + "/probes.csv")) << what;
  // stats.csv: identical but for the wall-clock column.
  auto strip_wall = [](const std::string& text) {
    std::istringstream in(text);
    std::string line, out;
    int wall = -1;
    while (std::getline(in, line)) {
      std::vector<std::string> cols;
      std::stringstream ls(line);
      std::string c;
      while (std::getline(ls, c, ',')) cols.push_back(c);
      if (wall < 0)
        for (size_t k = 0; k < cols.size(); ++k)
          if (cols[k] == "wall_s") wall = int(k);
      for (size_t k = 0; k < cols.size(); ++k)
        if (int(k) != wall) out += cols[k] + ",";
      out += "\n";
    }
    return out;
  };
  std::string sa = strip_wall(slurp(a + "/stats.csv")), sb = strip_wall(slurp(b + "/stats.csv"));
  EXPECT_EQ(sa, sb) << what;
  EXPECT_GT(std::count(sa.begin(), sa.end(), '\n'), 4);
}

// --- HDF5 reading of failure.h5 ----------------------------------------------------------
struct Failure {
  int64_t id = -1, step = -1;
  std::string quantity, message;
  size_t neighbours = 0;
};
Failure read_failure(const std::string& path) {
  Failure f;
  hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return f;
  auto i64 = [&](const char* name) {
    int64_t v = -1;
    hid_t a = H5Aopen(file, name, H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_INT64, &v);
    H5Aclose(a);
    return v;
  };
  auto str = [&](const char* name) {
    hid_t a = H5Aopen(file, name, H5P_DEFAULT);
    hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, H5T_VARIABLE);
    hid_t ft = H5Aget_type(a);
    H5Tset_cset(t, H5Tget_cset(ft));  // the writer stores UTF-8; HDF5 1.10 does not convert
    H5Tclose(ft);
    char* p = nullptr;
    H5Aread(a, t, &p);
    std::string s = p ? p : "";
    if (p) H5free_memory(p);
    H5Tclose(t);
    H5Aclose(a);
    return s;
  };
  f.id = i64("offender_id");
  f.step = i64("step");
  f.quantity = str("quantity");
  f.message = str("message");
  hid_t d = H5Dopen2(file, "neighbourhood/id", H5P_DEFAULT);
  if (d >= 0) {
    hid_t s = H5Dget_space(d);
    f.neighbours = size_t(H5Sget_simple_extent_npoints(s));
    std::vector<int64_t> ids(f.neighbours);
    if (!ids.empty()) H5Dread(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, ids.data());
    if (std::find(ids.begin(), ids.end(), f.id) == ids.end()) f.neighbours = 0;  // must contain the offender
    H5Sclose(s);
    H5Dclose(d);
  }
  H5Fclose(file);
  return f;
}
}  // namespace

// --- guards ---------------------------------------------------------------------------

struct GuardCase {
  const char* guard;
  const char* sets;
  const char* quantity;
};

class Guards : public ::testing::TestWithParam<GuardCase> {};

TEST_P(Guards, TripOnBlowUpWithExitCode3NamingTheParticleAndWriteFailureH5) {
  const GuardCase& c = GetParam();
  const std::string out = tmp(std::string("guard_") + c.guard);
  Result r = run("run " + kDam + " --backend cpu --progress none --end 0.3 --out " + out + " " + c.sets);
  ASSERT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find(std::string("guard '") + c.guard + "' tripped"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("particle id "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(level 0)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("at position ("), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(c.quantity), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(out + "/failure.h5")) << r.out;
  Failure f = read_failure(out + "/failure.h5");
  EXPECT_GE(f.id, 0);
  EXPECT_NE(r.out.find("particle id " + std::to_string(f.id) + " "), std::string::npos) << r.out;
  EXPECT_NE(f.quantity.find(c.quantity), std::string::npos) << f.quantity;
  EXPECT_GT(f.neighbours, 0u) << "the neighbourhood must contain the offender";
  EXPECT_GE(f.step, 1);
  EXPECT_NE(f.message.find(c.guard), std::string::npos);
  // Frames written before the trip are intact.
  EXPECT_GE(check_output_intact(out), 1u);
}

INSTANTIATE_TEST_SUITE_P(
    Reliability, Guards,
    ::testing::Values(
        // Viscous term far beyond its explicit stability limit: NaN within a step.
        GuardCase{"finite", "--set physics.viscosity=1e38 --set guards.density_max=0 --set guards.speed_limit=0 "
                            "--set guards.domain=false",
                  "position."},
        // Sound speed far too low for the column: the fluid compresses to twice rest density.
        GuardCase{"density", "--set physics.sound_speed=1.0 --set guards.speed_limit=0 --set guards.domain=false",
                  "density ratio rho/rho0"},
        // The same column at c0 = 1.5 m/s: particles overtake the speed of sound.
        GuardCase{"speed", "--set physics.sound_speed=1.5 --set guards.speed_limit=1.5 --set guards.density_max=0",
                  "speed |v|"},
        // The column thrown upwards out of the open top of the tank.
        GuardCase{"domain", "--set fluid[0].velocity=[0,40,0] --set physics.sound_speed=20 --set guards.speed_limit=0",
                  "position.y"}),
    [](const auto& info) { return std::string(info.param.guard); });

TEST(Guards, DefaultsDoNotTripOnAStableRun) {
  const std::string out = tmp("guard_stable");
  Result r = run("run " + kDam + " --backend cpu --progress none --end 0.15 --out " + out);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(out + "/failure.h5"));
}

// --- checkpoints and resume -------------------------------------------------------------

// Runs a scene uninterrupted (A) and resumes a copy of its output from an earlier
// checkpoint (B, with everything after the checkpoint deleted): B must equal A bit for bit.
void resume_equivalence(const std::string& name, const std::string& sets, double end) {
  const std::string a = tmp(name + "_a"), b = tmp(name + "_b");
  Result r = run("run " + kDam + " --backend cpu --progress none --out " + a + " --end " + std::to_string(end) +
                 " --set checkpoint.every_frames=2 --set checkpoint.keep=3 " + sets);
  ASSERT_EQ(r.code, 0) << r.out;
  fs::copy(a, b, fs::copy_options::recursive);
  // Keep only the oldest checkpoint; remove the frames and CSV rows written after it by
  // letting --resume truncate them (delete the frames to be sure they are recomputed).
  std::vector<std::string> cks;
  for (const auto& e : fs::directory_iterator(b + "/checkpoints")) cks.push_back(e.path().string());
  std::sort(cks.begin(), cks.end());
  ASSERT_GE(cks.size(), 2u) << "expected several checkpoints";
  for (size_t k = 1; k < cks.size(); ++k) fs::remove(cks[k]);
  const int64_t ck_frame = std::stoll(fs::path(cks[0]).stem().string().substr(11));
  for (const auto& e : fs::directory_iterator(b + "/frames"))
    if (std::stoll(e.path().stem().string()) > ck_frame) fs::remove(e.path());
  r = run("run --resume " + b + " --backend cpu --progress none");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("resuming from"), std::string::npos) << r.out;
  expect_frames_identical(a, b, name);
}

TEST(Checkpoint, ResumeIsBitIdenticalOnCpu) { resume_equivalence("single", "", 0.1); }

TEST(Checkpoint, ResumeIsBitIdenticalWithSplitAndMerge) {
  resume_equivalence("adaptive", "--set adaptivity.enabled=true", 0.08);
}

TEST(Checkpoint, ResumeWithoutCheckpointOrWithSceneIsExitCode2) {
  const std::string out = tmp("nock");
  fs::create_directories(out);
  Result r = run("run --resume " + out + " --backend cpu --progress none");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no checkpoint"), std::string::npos) << r.out;
  r = run("run " + kDam + " --resume " + out + " --backend cpu");
  EXPECT_EQ(r.code, 2) << r.out;
  // A corrupt checkpoint names the file.
  fs::create_directories(out + "/checkpoints");
  std::ofstream(out + "/checkpoints/checkpoint_000004.h5") << "not hdf5";
  r = run("run --resume " + out + " --backend cpu --progress none");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("checkpoint_000004.h5"), std::string::npos) << r.out;
}

TEST(Checkpoint, CtrlCLeavesAResumableCheckpointAndTheResumedRunMatches) {
  const std::string full = tmp("sigint_full"), cut = tmp("sigint_cut");
  const double end = 0.12;
  const std::vector<std::string> common{"--backend", "cpu", "--progress", "none", "--end", std::to_string(end),
                                        "--set", "checkpoint.every_frames=0"};
  Result r = run("run " + kDam + " --backend cpu --progress none --end " + std::to_string(end) +
                 " --set checkpoint.every_frames=0 --out " + full);
  ASSERT_EQ(r.code, 0) << r.out;
  std::vector<std::string> args{"run", kDam, "--out", cut};
  args.insert(args.end(), common.begin(), common.end());
  pid_t pid = spawn(args, cut + ".log");
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(wait_for_file(cut + "/frames/000004.h5", 60));
  kill(pid, SIGINT);
  EXPECT_EQ(wait_code(pid), 130) << slurp(cut + ".log");
  ASSERT_TRUE(fs::exists(cut + "/checkpoints")) << slurp(cut + ".log");
  EXPECT_FALSE(fs::is_empty(cut + "/checkpoints"));
  check_output_intact(cut);
  r = run("run --resume " + cut + " --backend cpu --progress none");
  ASSERT_EQ(r.code, 0) << r.out;
  expect_frames_identical(full, cut, "sigint");
}

TEST(CrashSafety, SigkillAtRandomMomentsLeavesEveryFrameReadable) {
  std::mt19937 rng(std::random_device{}());
  for (int trial = 0; trial < 3; ++trial) {
    const std::string out = tmp("sigkill_" + std::to_string(trial));
    pid_t pid = spawn({"run", kDam, "--out", out, "--backend", "cpu", "--progress", "none", "--end", "0.6", "--set",
                       "checkpoint.every_frames=2"},
                      out + ".log");
    ASSERT_GT(pid, 0);
    ASSERT_TRUE(wait_for_file(out + "/frames/000001.h5", 60));
    int ms = std::uniform_int_distribution<int>(0, 1500)(rng);
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
    kill(pid, SIGKILL);
    EXPECT_EQ(wait_code(pid), 128 + SIGKILL);
    SCOPED_TRACE("killed after " + std::to_string(ms) + " ms");
    EXPECT_GE(check_output_intact(out, true), 1u);
    // The newest checkpoint (if one was completed yet: a kill during the first write
    // leaves only checkpoint_*.h5.tmp, which --resume ignores) resumes; without one,
    // --resume refuses with exit 2 and says why.
    bool complete = false;
    if (fs::exists(out + "/checkpoints"))
      for (const auto& e : fs::directory_iterator(out + "/checkpoints"))
        if (e.path().extension() == ".h5") complete = true;
    if (!complete) {
      Result r = run("run --resume " + out + " --backend cpu --progress none --end 0.1");
      EXPECT_EQ(r.code, 2) << r.out;
      EXPECT_NE(r.out.find("no checkpoint found"), std::string::npos) << r.out;
    } else {
      Result r = run("run --resume " + out + " --backend cpu --progress none --end 0.1");
      EXPECT_TRUE(r.code == 0) << r.out;
      check_output_intact(out);
    }
  }
}

// --- background writes (output.background_writes) --------------------------------------

// Frames and checkpoints written on the writer's thread are the files a run writes when
// it writes each one before the next step.
TEST(BackgroundWrites, SameOutputAsWritingBeforeTheNextStep) {
  const std::string a = tmp("bg_on"), b = tmp("bg_off");
  const std::string common = " --backend cpu --progress none --end 0.15 --set checkpoint.every_frames=2 "
                             "--set checkpoint.keep=10";
  Result r = run("run " + kDam + " --out " + a + common);
  ASSERT_EQ(r.code, 0) << r.out;
  r = run("run " + kDam + " --out " + b + common + " --set output.background_writes=false");
  ASSERT_EQ(r.code, 0) << r.out;
  expect_frames_identical(a, b, "background writes");
  check_output_intact(a);
  auto names = [](const std::string& dir) {
    std::vector<std::string> v;
    for (const auto& e : fs::directory_iterator(dir + "/checkpoints")) v.push_back(e.path().filename().string());
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_EQ(names(a), names(b));
  EXPECT_GE(names(a).size(), 2u);
}

// A frame file that cannot be written stops the run (exit 3) with a message naming it,
// in both modes; the frames before it are intact.
TEST(BackgroundWrites, AFileThatCannotBeWrittenStopsTheRunNamingIt) {
  for (const char* mode : {"true", "false"}) {
    SCOPED_TRACE(std::string("background_writes = ") + mode);
    const std::string out = tmp(std::string("bg_fail_") + mode);
    fs::create_directories(out + "/frames/000003.h5.tmp");  // a directory where the file must go
    Result r = run("run " + kDam + " --backend cpu --progress none --end 0.3 --out " + out +
                   " --set output.background_writes=" + mode);
    EXPECT_EQ(r.code, 3) << r.out;
    EXPECT_NE(r.out.find("frames/000003.h5.tmp"), std::string::npos) << r.out;
    EXPECT_EQ(check_output_intact(out, true), 3u);
    for (int f = 0; f < 3; ++f) EXPECT_TRUE(fs::exists(out + "/frames/00000" + std::to_string(f) + ".h5"));
  }
}

// --- scene validation: malformed scenes, each with file, line and key ------------------

namespace {
const char* kBase = R"([domain]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.4]
[resolution]
spacing = 0.02
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
)";
// Nine small boxes along z beside the fluid: one more than a scene may have.
std::string nine_obstacles() {
  std::string t;
  for (int k = 0; k < 9; ++k)
    t += "[[obstacle]]\nname = \"o" + std::to_string(k) + "\"\nmin = [0.3, 0.0, " + std::to_string(0.04 * k) +
         "]\nmax = [0.35, 0.05, " + std::to_string(0.04 * k + 0.03) + "]\n";
  return t;
}
struct BadScene {
  std::string replace_from, replace_to;  // applied to kBase
  std::string append;
  std::string line_marker;               // text on the offending line ("" = no line)
  std::vector<std::string> expect;       // substrings of the message
};
std::string validation_error(const BadScene& c, std::string& text) {
  text = kBase;
  if (!c.replace_from.empty()) {
    size_t p = text.find(c.replace_from);
    if (p == std::string::npos) return "bad test: replace_from not found";
    text.replace(p, c.replace_from.size(), c.replace_to);
  }
  text += c.append;
  try {
    sph::SceneConfig sc = sph::load_scene_from_string(text, "bad.toml");
    sc.root.finish();
  } catch (const sph::ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(SceneValidation, MalformedScenesNameFileLineAndKey) {
  const std::vector<BadScene> cases = {
      {"", "", "[physics]\nrho00 = 1000.0\n", "rho00", {"physics.rho00", "did you mean 'rho0'"}},
      {"", "", "[physics]\nrho0 = -1.0\n", "rho0", {"physics.rho0"}},
      {"", "", "[physics]\ngamma = 20\n", "gamma", {"physics.gamma"}},
      {"", "", "[physics]\nviscosity = \"thick\"\n", "viscosity", {"physics.viscosity"}},
      {"", "", "[physics]\ngravity = [0.0, -9.81]\n", "gravity", {"physics.gravity"}},
      {"spacing = 0.02", "spacing = 0.0", "", "spacing", {"resolution.spacing"}},
      {"", "", "[time]\ndt = 1.0\n", "dt", {"time.dt", "CFL"}},
      {"", "", "[time]\ndt = \"fast\"\n", "dt", {"time.dt"}},
      {"", "", "[time]\nend = -1.0\n", "end", {"time.end"}},
      {"", "", "[time]\nframe_rate = 0\n", "frame_rate", {"time.frame_rate"}},
      {"max = [0.2, 0.2, 0.2]", "max = [0.5, 0.2, 0.2]", "", "max = [0.5", {"fluid[0].max", "outside the domain"}},
      {"max = [0.2, 0.2, 0.2]", "max = [0.2, -0.1, 0.2]", "", "max = [0.2, -0.1", {"fluid[0].max"}},
      {"max = [0.4, 0.4, 0.4]", "max = [0.4, -0.4, 0.4]", "", "max = [0.4, -0.4", {"domain.max"}},
      {"", "", "[[obstacle]]\nname = \"rock\"\nmin = [0.1, 0.0, 0.1]\nmax = [0.3, 0.1, 0.3]\n", "",
       {"overlaps obstacle 'rock'"}},
      {"", "", "[[obstacle]]\nname = \"rock\"\nmin = [0.3, 0.0, 0.3]\nmax = [0.5, 0.1, 0.35]\n", "max = [0.5",
       {"obstacle[0].max", "outside the domain"}},
      {"max = [0.2, 0.2, 0.2]", "max = [0.01, 0.2, 0.2]", "", "spacing", {"resolution.spacing", "no particle"}},
      {"spacing = 0.02", "spacing = 0.0001", "", "spacing", {"resolution.spacing", "1000 million"}},
      {"", "", "[guards]\ndensity_max = 0.5\n", "density_max", {"guards.density_max"}},
      {"", "", "[guards]\ncheck_every = 0\n", "check_every", {"guards.check_every"}},
      {"", "", "[guards]\nspeed_limit = -3.0\n", "speed_limit", {"guards.speed_limit"}},
      {"", "", "[guards]\ndensty_max = 3.0\n", "densty_max", {"guards.densty_max", "did you mean 'density_max'"}},
      {"", "", "[guards]\nfinite = \"yes\"\n", "finite", {"guards.finite"}},
      {"", "", "[guards]\ndensity_min = 1.5\n", "density_min", {"guards.density_min"}},
      {"", "", "[checkpoint]\nevery_frames = -1\n", "every_frames", {"checkpoint.every_frames"}},
      {"", "", "[checkpoint]\nkeep = 0\n", "keep", {"checkpoint.keep"}},
      {"", "", "[checkpoint]\nevery_frame = 5\n", "every_frame", {"checkpoint.every_frame", "did you mean 'every_frames'"}},
      {"", "", "[adaptivity]\ncapacity_factor = 0.5\n", "capacity_factor", {"adaptivity.capacity_factor"}},
      {"", "", "[adaptivity]\nenabled = 3\n", "enabled", {"adaptivity.enabled"}},
      {"", "", "[camera]\nfov = 200.0\n", "fov", {"camera.fov"}},
      {"", "", "[[probe]]\nname = \"p\"\ntype = \"speed\"\n", "type", {"probe[0].type"}},
      {"", "", "[domain]\nopen_top = true\n", "", {"bad.toml"}},  // table defined twice: TOML syntax
      {"spacing = 0.02", "spacing = 0.02\ntarget_count = 1000", "", "target_count", {"target_count"}},
      {"", "", "[output]\nframe_every = 0\n", "frame_every", {"output.frame_every"}},
      {"", "", "[[obstacle]]\nname = \"rock, left\"\nmin = [0.3, 0.0, 0.3]\nmax = [0.35, 0.1, 0.35]\n",
       "rock, left", {"obstacle[0].name", "comma"}},
      {"", "", nine_obstacles(), "", {"9 [[obstacle]] entries", "at most 8"}},
      {"", "", "[adaptivity]\nenabled = true\n[time]\nvelocity_limit_alpha = 0.1\n", "velocity_limit_alpha",
       {"time.velocity_limit_alpha", "strategies.blending.alpha"}},
      // An optional key asked for with has() still gets a suggestion.
      {"", "", "[performance]\nneighbour_list = 0\n", "neighbour_list", {"did you mean 'neighbor_list'"}},
      // Found by the fuzzer: toml++ 3.3.0 asserts on this in debug builds; a clean error here.
      {"", "", "[#", "[#", {"bad.toml", "TOML syntax error"}},
  };
  ASSERT_GE(cases.size(), 30u);
  for (size_t k = 0; k < cases.size(); ++k) {
    const BadScene& c = cases[k];
    std::string text;
    std::string msg = validation_error(c, text);
    SCOPED_TRACE("case " + std::to_string(k) + ":\n" + text);
    ASSERT_FALSE(msg.empty()) << "the scene was accepted";
    EXPECT_EQ(msg.rfind("bad.toml", 0), 0u) << "message must start with the file: " << msg;
    for (const auto& e : c.expect) EXPECT_NE(msg.find(e), std::string::npos) << "expected '" << e << "' in: " << msg;
    if (!c.line_marker.empty()) {
      // The line of the last occurrence of the marker (appended keys come last).
      size_t pos = text.rfind(c.line_marker);
      ASSERT_NE(pos, std::string::npos);
      int line = 1 + int(std::count(text.begin(), text.begin() + long(pos), '\n'));
      EXPECT_NE(msg.find("bad.toml:" + std::to_string(line) + ":"), std::string::npos)
          << "expected line " << line << " in: " << msg;
    }
  }
}

TEST(SceneValidation, ProgramExitsWith2ForGuardAndCheckpointErrors) {
  Result r = run("run " + kDam + " --backend cpu --progress none --out " + tmp("v1") + " --set guards.density_max=0.5");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("guards.density_max"), std::string::npos) << r.out;
  r = run("run " + kDam + " --backend cpu --progress none --out " + tmp("v2") + " --set guards.sped_limit=3");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("did you mean 'speed_limit'"), std::string::npos) << r.out;
  r = run("run " + kDam + " --backend cpu --progress none --out " + tmp("v3") + " --set checkpoint.keep=0");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("checkpoint.keep"), std::string::npos) << r.out;
}
