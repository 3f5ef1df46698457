// Tests of core/io/output: HDF5 frames and static file round trips, XDMF index, CSV logs,
// atomic writes and error reporting.
#include "core/io/output.h"
#include "core/io/background_writer.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using sph::FrameSnapshot;
using sph::OutputWriter;
using sph::StaticSnapshot;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot read " << p;
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

size_t count_of(const std::string& text, const std::string& needle) {
  size_t n = 0;
  for (size_t pos = text.find(needle); pos != std::string::npos;
       pos = text.find(needle, pos + needle.size()))
    ++n;
  return n;
}

template <class T>
bool bit_equal(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

FrameSnapshot random_frame(int64_t frame, double time, int64_t step, size_t n, bool with_state,
                           bool with_blend, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-2.0f, 2.0f), vel(-5.0f, 5.0f), pos01(0.0f, 1.0f);
  std::uniform_int_distribution<int> lvl(0, 1), st(0, 2);
  std::uniform_int_distribution<int64_t> ids(0, std::numeric_limits<int64_t>::max());
  FrameSnapshot f;
  f.frame = frame;
  f.time = time;
  f.step = step;
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      f.position.push_back(pos(rng));
      f.velocity.push_back(vel(rng));
    }
    f.density.push_back(1000.0f + pos(rng));
    f.pressure.push_back(1.0e5f * pos01(rng));
    f.mass.push_back(1.0e-3f * pos01(rng));
    f.h.push_back(0.01f + 0.01f * pos01(rng));
    f.level.push_back(static_cast<int8_t>(lvl(rng)));
    f.id.push_back(ids(rng));
    if (with_state) f.state.push_back(static_cast<int8_t>(st(rng)));
    if (with_blend) f.blend.push_back(pos01(rng));
  }
  if (n >= 4) {  // values whose bits must survive unchanged
    f.position[0] = -0.0f;
    f.position[1] = std::numeric_limits<float>::denorm_min();
    f.position[2] = std::numeric_limits<float>::max();
    f.velocity[0] = std::numeric_limits<float>::quiet_NaN();
    f.velocity[1] = -std::numeric_limits<float>::infinity();
    f.id[0] = std::numeric_limits<int64_t>::min();
    f.id[1] = -1;
    f.level[0] = -128;
  }
  return f;
}

void expect_same_frame(const FrameSnapshot& a, const FrameSnapshot& b) {
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.frame, b.frame);
  EXPECT_EQ(a.count(), b.count());
  EXPECT_TRUE(bit_equal(a.position, b.position)) << "position";
  EXPECT_TRUE(bit_equal(a.velocity, b.velocity)) << "velocity";
  EXPECT_TRUE(bit_equal(a.density, b.density)) << "density";
  EXPECT_TRUE(bit_equal(a.pressure, b.pressure)) << "pressure";
  EXPECT_TRUE(bit_equal(a.mass, b.mass)) << "mass";
  EXPECT_TRUE(bit_equal(a.h, b.h)) << "h";
  EXPECT_TRUE(bit_equal(a.blend, b.blend)) << "blend";
  EXPECT_TRUE(bit_equal(a.level, b.level)) << "level";
  EXPECT_TRUE(bit_equal(a.state, b.state)) << "state";
  EXPECT_TRUE(bit_equal(a.id, b.id)) << "id";
}

std::vector<fs::path> tmp_files_under(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().extension() == ".tmp") out.push_back(e.path());
  return out;
}

template <class Fn>
std::string error_of(Fn&& fn) {
  try {
    fn();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::runtime_error thrown";
  return {};
}

class OutputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    m_root = fs::temp_directory_path() /
             ("spindrift_test_output_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
    fs::remove_all(m_root);
    m_out = m_root / "run";
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(m_root, ec);
  }
  fs::path m_root, m_out;
};

TEST_F(OutputTest, CreatesDirectoriesAndResolvedScene) {
  const std::string toml = "[scene]\nname = \"dam break\"\ndx = 0.01\n";
  OutputWriter w(m_out.string(), toml);
  EXPECT_EQ(w.dir(), m_out.string());
  EXPECT_TRUE(fs::is_directory(m_out));
  EXPECT_TRUE(fs::is_directory(m_out / "frames"));
  EXPECT_EQ(slurp(m_out / "scene.resolved.toml"), toml);
  EXPECT_FALSE(fs::exists(m_out / "fluid.xdmf"));
  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

TEST_F(OutputTest, FramesRoundTripAndXdmfIndex) {
  OutputWriter w(m_out.string(), "x = 1\n");
  const FrameSnapshot f0 = random_frame(0, 0.0, 0, 0, false, false, 1);
  const FrameSnapshot f1 = random_frame(1, 0.25, 2000, 1000, true, true, 2);
  const FrameSnapshot f2 = random_frame(2, 0.5, 4000, 1000, false, false, 3);

  testing::internal::CaptureStderr();
  w.write_frame(f0);
  const std::string first_xdmf = slurp(m_out / "fluid.xdmf");
  w.write_frame(f1);
  w.write_frame(f2);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");

  EXPECT_EQ(count_of(first_xdmf, "<Grid Name=\"frame_"), 1u);
  EXPECT_NE(first_xdmf.find("NumberOfElements=\"0\""), std::string::npos);

  ASSERT_TRUE(fs::exists(m_out / "frames" / "000000.h5"));
  ASSERT_TRUE(fs::exists(m_out / "frames" / "000001.h5"));
  ASSERT_TRUE(fs::exists(m_out / "frames" / "000002.h5"));

  const FrameSnapshot r0 = sph::read_frame((m_out / "frames" / "000000.h5").string());
  const FrameSnapshot r1 = sph::read_frame((m_out / "frames" / "000001.h5").string());
  const FrameSnapshot r2 = sph::read_frame((m_out / "frames" / "000002.h5").string());
  expect_same_frame(f0, r0);
  expect_same_frame(f1, r1);
  expect_same_frame(f2, r2);
  EXPECT_EQ(r0.count(), 0u);
  EXPECT_EQ(r1.count(), 1000u);
  EXPECT_EQ(r1.state.size(), 1000u);
  EXPECT_EQ(r1.blend.size(), 1000u);
  EXPECT_TRUE(r2.state.empty());
  EXPECT_TRUE(r2.blend.empty());
  EXPECT_TRUE(std::isnan(r1.velocity[0]));

  const std::string x = slurp(m_out / "fluid.xdmf");
  EXPECT_EQ(x.rfind("<?xml", 0), 0u);
  EXPECT_NE(x.find("<Xdmf Version=\"3.0\">"), std::string::npos);
  EXPECT_EQ(count_of(x, "CollectionType=\"Temporal\""), 1u);
  EXPECT_EQ(count_of(x, "<Grid Name=\"frame_"), 3u);
  EXPECT_NE(x.find("<Time Value=\"0\"/>"), std::string::npos);
  EXPECT_NE(x.find("<Time Value=\"0.25\"/>"), std::string::npos);
  EXPECT_NE(x.find("<Time Value=\"0.5\"/>"), std::string::npos);
  EXPECT_EQ(count_of(x, "TopologyType=\"Polyvertex\""), 3u);
  EXPECT_EQ(count_of(x, "NumberOfElements=\"0\""), 1u);
  EXPECT_EQ(count_of(x, "NumberOfElements=\"1000\""), 2u);
  EXPECT_NE(x.find(">frames/000001.h5:/fluid/connectivity<"), std::string::npos);
  EXPECT_NE(x.find(">frames/000001.h5:/fluid/position<"), std::string::npos);
  EXPECT_NE(x.find("Dimensions=\"1000 3\" NumberType=\"Float\" Precision=\"4\" Format=\"HDF\">"
                   "frames/000002.h5:/fluid/velocity<"),
            std::string::npos);
  EXPECT_NE(x.find("NumberType=\"Int\" Precision=\"8\" Format=\"HDF\">frames/000001.h5:/fluid/id<"),
            std::string::npos);
  EXPECT_NE(x.find("Precision=\"1\" Format=\"HDF\">frames/000001.h5:/fluid/level<"),
            std::string::npos);
  EXPECT_EQ(count_of(x, "<Geometry GeometryType=\"XYZ\">"), 3u);
  for (const char* a : {"velocity", "density", "pressure", "mass", "h", "level", "id"})
    EXPECT_EQ(count_of(x, std::string("<Attribute Name=\"") + a + "\""), 3u) << a;
  EXPECT_EQ(count_of(x, "<Attribute Name=\"state\""), 1u);  // only frame 1 has state/blend
  EXPECT_EQ(count_of(x, "<Attribute Name=\"blend\""), 1u);
  EXPECT_EQ(count_of(x, ">frames/000001.h5:/fluid/state<"), 1u);
  EXPECT_EQ(count_of(x, "<Attribute "), count_of(x, "Center=\"Node\""));
  // Balanced tags (a cheap well-formedness check).
  EXPECT_EQ(count_of(x, "<Grid "), count_of(x, "</Grid>"));
  EXPECT_EQ(count_of(x, "<Attribute "), count_of(x, "</Attribute>"));
  EXPECT_EQ(count_of(x, "<DataItem "), count_of(x, "</DataItem>"));
  EXPECT_EQ(count_of(x, "<Topology "), count_of(x, "</Topology>"));
  EXPECT_EQ(count_of(x, "<Geometry "), count_of(x, "</Geometry>"));
  EXPECT_EQ(count_of(x, "<Domain>"), 1u);
  EXPECT_EQ(count_of(x, "</Domain>"), 1u);
  EXPECT_NE(x.find("</Xdmf>"), std::string::npos);

  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

TEST_F(OutputTest, RewrittenFrameIsListedOnceAndStaleTmpIsReplaced) {
  OutputWriter w(m_out.string(), "");
  // Leftover of a run killed while writing frame 5.
  { std::ofstream(m_out / "frames" / "000005.h5.tmp") << "garbage"; }
  w.write_frame(random_frame(5, 1.0, 10, 3, false, true, 4));
  const FrameSnapshot again = random_frame(5, 1.0, 10, 7, true, false, 5);
  w.write_frame(again);
  expect_same_frame(again, sph::read_frame((m_out / "frames" / "000005.h5").string()));
  const std::string x = slurp(m_out / "fluid.xdmf");
  EXPECT_EQ(count_of(x, "<Grid Name=\"frame_000005\""), 1u);
  EXPECT_EQ(count_of(x, "NumberOfElements=\"7\""), 1u);
  EXPECT_EQ(count_of(x, "<Attribute Name=\"state\""), 1u);
  EXPECT_EQ(count_of(x, "<Attribute Name=\"blend\""), 0u);
  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

TEST_F(OutputTest, StaticRoundTrip) {
  OutputWriter w(m_out.string(), "");
  StaticSnapshot s;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const size_t m = 321;
  for (size_t i = 0; i < m; ++i) {
    for (int k = 0; k < 3; ++k) s.position.push_back(u(rng));
    s.volume.push_back(1e-6f * (1.5f + u(rng)));
    s.object.push_back(static_cast<int32_t>(i % 3));
  }
  s.object_names = {"tank", "cylinder", "wedge"};
  w.write_static(s);
  const StaticSnapshot r = sph::read_static((m_out / "static.h5").string());
  EXPECT_TRUE(bit_equal(s.position, r.position));
  EXPECT_TRUE(bit_equal(s.volume, r.volume));
  EXPECT_TRUE(bit_equal(s.object, r.object));
  EXPECT_EQ(r.object_names, s.object_names);

  // Empty boundary: rewritten in place, still readable.
  w.write_static(StaticSnapshot{});
  const StaticSnapshot e = sph::read_static((m_out / "static.h5").string());
  EXPECT_TRUE(e.position.empty());
  EXPECT_TRUE(e.volume.empty());
  EXPECT_TRUE(e.object.empty());
  EXPECT_TRUE(e.object_names.empty());
  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

TEST_F(OutputTest, CsvHeadersAndRows) {
  {
    OutputWriter w(m_out.string(), "");
    w.set_probe_columns({"p_gauge1", "p_gauge2"});
    w.append_probes(0.1, {101325.0, 1.0 / 3.0});
    w.append_probes(0.25, {-2.5, 1e20});
    w.set_stats_columns({"step", "time", "n_fluid", "ekin"});
    w.append_stats({2000.0, 0.25, 123456789012.0, 1.5e-7});
    // Rows are flushed as they are appended: visible before flush() or destruction.
    EXPECT_EQ(slurp(m_out / "stats.csv"), "step,time,n_fluid,ekin\n2000,0.25,123456789012,1.5e-07\n");
    w.append_stats({2001.0, 0.2500125, 0.0, -0.0});
    w.flush();
  }
  EXPECT_EQ(slurp(m_out / "probes.csv"),
            "time,p_gauge1,p_gauge2\n0.1,101325,0.333333333\n0.25,-2.5,1e+20\n");
  EXPECT_EQ(slurp(m_out / "stats.csv"),
            "step,time,n_fluid,ekin\n2000,0.25,123456789012,1.5e-07\n2001,0.2500125,0,-0\n");
}

TEST_F(OutputTest, CsvColumnCountMismatchThrows) {
  OutputWriter w(m_out.string(), "");
  EXPECT_THROW(w.append_probes(0.0, {}), std::runtime_error);  // no columns set yet
  EXPECT_THROW(w.append_stats({1.0}), std::runtime_error);
  w.set_probe_columns({"a", "b"});
  w.set_stats_columns({"step", "time"});
  EXPECT_THROW(w.append_probes(0.0, {1.0}), std::runtime_error);
  EXPECT_THROW(w.append_probes(0.0, {1.0, 2.0, 3.0}), std::runtime_error);
  EXPECT_THROW(w.append_stats({1.0, 2.0, 3.0}), std::runtime_error);
  EXPECT_NO_THROW(w.append_probes(0.0, {1.0, 2.0}));
  EXPECT_NO_THROW(w.append_stats({1.0, 2.0}));
  w.flush();
  EXPECT_EQ(slurp(m_out / "probes.csv"), "time,a,b\n0,1,2\n");
  EXPECT_EQ(slurp(m_out / "stats.csv"), "step,time\n1,2\n");
}

TEST_F(OutputTest, MismatchedVectorSizesThrowNamingTheField) {
  OutputWriter w(m_out.string(), "");
  const FrameSnapshot good = random_frame(0, 0.0, 0, 10, true, true, 8);

  FrameSnapshot f = good;
  f.position.pop_back();
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("position"), std::string::npos);
  f = good;
  f.velocity.resize(10);
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("velocity"), std::string::npos);
  f = good;
  f.density.push_back(1.0f);
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("density"), std::string::npos);
  f = good;
  f.level.clear();
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("level"), std::string::npos);
  f = good;
  f.blend.resize(9);
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("blend"), std::string::npos);
  f = good;
  f.state.resize(11);
  EXPECT_NE(error_of([&] { w.write_frame(f); }).find("state"), std::string::npos);

  StaticSnapshot s;
  s.position = {0, 0, 0, 1, 1, 1};
  s.volume = {1e-6f};
  s.object = {0, 0};
  EXPECT_NE(error_of([&] { w.write_static(s); }).find("volume"), std::string::npos);

  // Nothing was written for the rejected inputs.
  EXPECT_FALSE(fs::exists(m_out / "frames" / "000000.h5"));
  EXPECT_FALSE(fs::exists(m_out / "static.h5"));
  EXPECT_FALSE(fs::exists(m_out / "fluid.xdmf"));
  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

TEST_F(OutputTest, UnwritableDirectoryThrowsNamingThePath) {
  const std::string msg = error_of([] { OutputWriter w("/proc/forbidden/x", ""); });
  EXPECT_NE(msg.find("/proc/forbidden"), std::string::npos) << msg;

  // A regular file where a directory should be.
  fs::create_directories(m_root);
  { std::ofstream(m_root / "plainfile") << "x"; }
  const std::string bad = (m_root / "plainfile" / "run").string();
  const std::string msg2 = error_of([&] { OutputWriter w(bad, ""); });
  EXPECT_NE(msg2.find(bad), std::string::npos) << msg2;
}

TEST_F(OutputTest, HdfFailureBecomesExceptionWithPathAndReason) {
  OutputWriter w(m_out.string(), "");
  fs::remove_all(m_out / "frames");  // frames directory vanished under a running writer
  testing::internal::CaptureStderr();
  const std::string msg = error_of([&] { w.write_frame(random_frame(3, 0.0, 0, 5, false, false, 9)); });
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");  // HDF5 printed nothing itself
  EXPECT_NE(msg.find("frames/000003.h5.tmp"), std::string::npos) << msg;
  EXPECT_NE(msg.find(std::strerror(ENOENT)), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(m_out / "fluid.xdmf"));

  const std::string missing = (m_out / "nope.h5").string();
  testing::internal::CaptureStderr();
  const std::string msg2 = error_of([&] { sph::read_frame(missing); });
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  EXPECT_NE(msg2.find(missing), std::string::npos) << msg2;

  // A file that is not HDF5 at all.
  const fs::path junk = m_out / "junk.h5";
  { std::ofstream(junk) << "not an hdf5 file"; }
  const std::string msg3 = error_of([&] { sph::read_frame(junk.string()); });
  EXPECT_NE(msg3.find(junk.string()), std::string::npos) << msg3;
}

// A writer killed with SIGKILL at arbitrary moments leaves only complete files behind:
// every frames/*.h5 reads back, fluid.xdmf is whole and names only existing frames, and
// stats.csv holds only complete rows. (Leftover *.tmp files are expected after a kill.)
TEST_F(OutputTest, KilledWriterLeavesOnlyCompleteFiles) {
  const int delays_ms[] = {15, 40, 90};
  size_t total_frames = 0;  // over the three kills: the checks above ran on real files
  for (int delay : delays_ms) {
    const fs::path dir = m_root / ("killed_" + std::to_string(delay));
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      try {
        OutputWriter w(dir.string(), "k = 1\n");
        w.set_stats_columns({"step", "time", "value"});
        for (int64_t i = 0; i < 100000; ++i) {
          w.write_frame(random_frame(i, 0.01 * static_cast<double>(i), 10 * i, 2000, true, true,
                                     static_cast<uint32_t>(i)));
          w.append_stats({static_cast<double>(10 * i), 0.01 * static_cast<double>(i), 1.0 / 3.0});
        }
      } catch (...) {
        ::_exit(3);
      }
      ::_exit(0);
    }
    ::usleep(static_cast<useconds_t>(delay) * 1000);
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status)) << "writer finished or failed before the kill";

    size_t frames = 0;
    if (fs::exists(dir / "frames")) {
      for (const auto& e : fs::directory_iterator(dir / "frames")) {
        if (e.path().extension() != ".h5") continue;
        const FrameSnapshot f = sph::read_frame(e.path().string());
        EXPECT_EQ(f.count(), 2000u) << e.path();
        EXPECT_EQ(f.blend.size(), 2000u) << e.path();
        ++frames;
      }
    }
    total_frames += frames;
    if (fs::exists(dir / "fluid.xdmf")) {
      const std::string x = slurp(dir / "fluid.xdmf");
      EXPECT_EQ(x.rfind("<?xml", 0), 0u);
      EXPECT_NE(x.find("</Xdmf>\n"), std::string::npos);
      const size_t listed = count_of(x, "<Grid Name=\"frame_");
      EXPECT_LE(listed, frames);
      for (size_t i = 0; i < listed; ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "%06zu.h5", i);
        EXPECT_TRUE(fs::exists(dir / "frames" / name)) << name;
      }
    }
    if (fs::exists(dir / "stats.csv")) {
      const std::string csv = slurp(dir / "stats.csv");
      ASSERT_FALSE(csv.empty());
      EXPECT_EQ(csv.back(), '\n');
      std::istringstream lines(csv);
      std::string line;
      std::getline(lines, line);
      EXPECT_EQ(line, "step,time,value");
      while (std::getline(lines, line)) EXPECT_EQ(count_of(line, ","), 2u) << line;
    }
  }
  EXPECT_GT(total_frames, 0u) << "no frame was written before any of the kills: nothing was checked";
}

// --- BackgroundWriter: frame and checkpoint files on a thread of their own -------------

// Jobs run one at a time in submission order, on another thread, all of them by wait();
// no more than max_pending wait at once (submit blocks), so queued snapshots stay bounded.
TEST(BackgroundWriter, RunsEveryJobInOrderOnAnotherThreadWithABoundedQueue) {
  for (size_t max_pending : {size_t(1), size_t(3)}) {
    sph::BackgroundWriter w(true, max_pending);
    std::vector<int> order;  // written by the worker only
    std::atomic<int> running{0}, most_running{0};
    std::atomic<bool> other_thread{true};
    const auto caller = std::this_thread::get_id();
    // The first job holds the worker until the caller has queued max_pending more behind
    // it (those submits need no free slot beyond the bound), so the queue is known to
    // reach its bound: peak_pending must then be exactly max_pending.
    std::atomic<bool> gate{false};
    for (int k = 0; k < 12; ++k) {
      w.submit([&, k] {
        const int r = ++running;
        if (r > most_running) most_running = r;
        if (std::this_thread::get_id() == caller) other_thread = false;
        if (k == 0) {
          const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
          while (!gate && std::chrono::steady_clock::now() < until)
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(3));
        order.push_back(k);
        --running;
      });
      if (k == int(max_pending)) gate = true;
    }
    w.wait();
    ASSERT_EQ(order.size(), 12u);
    for (int k = 0; k < 12; ++k) EXPECT_EQ(order[k], k);
    EXPECT_EQ(w.completed(), 12u);
    EXPECT_EQ(most_running.load(), 1) << "jobs must not overlap";
    EXPECT_TRUE(other_thread.load());
    EXPECT_EQ(w.peak_pending(), max_pending) << "the queue must fill to its bound and no further";
  }
}

// A failing job: its message comes back from the next submit() or wait() on the caller's
// thread, and the jobs queued after it are dropped (they would fail the same way).
TEST(BackgroundWriter, AFailureResurfacesOnTheCallersThreadAndStopsTheQueue) {
  sph::BackgroundWriter w(true, 4);
  std::atomic<int> ran{0};
  std::atomic<bool> release{false};
  w.submit([&] {
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    throw std::runtime_error("cannot write 'frames/000007.h5.tmp': No space left on device");
  });
  w.submit([&] { ++ran; });
  w.submit([&] { ++ran; });
  release = true;
  std::string msg;
  try {
    w.wait();
  } catch (const std::exception& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("frames/000007.h5.tmp"), std::string::npos) << msg;
  EXPECT_EQ(ran.load(), 0) << "jobs after a failure are dropped";
  // Later submits report the same failure instead of queueing.
  std::string again;
  try {
    w.submit([&] { ++ran; });
  } catch (const std::exception& e) {
    again = e.what();
  }
  EXPECT_EQ(again, msg);
  EXPECT_EQ(w.wait_quietly(), msg);
  EXPECT_EQ(ran.load(), 0);
}

// The destructor finishes every queued job: a run that stops (an exception unwinding
// past the writer) loses no frame it had already handed over.
TEST(BackgroundWriter, DestructorFinishesQueuedJobs) {
  std::atomic<int> ran{0};
  {
    sph::BackgroundWriter w(true, 8);
    for (int k = 0; k < 6; ++k)
      w.submit([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        ++ran;
      });
  }
  EXPECT_EQ(ran.load(), 6);
  // A failure that nobody asked for is printed when the writer goes.
  testing::internal::CaptureStderr();
  {
    sph::BackgroundWriter w(true, 2);
    w.submit([] { throw std::runtime_error("disk gone"); });
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("output not written: disk gone"), std::string::npos) << err;
}

// threaded = false: every job runs inside submit() on the caller's thread, and its
// exception comes straight out of submit().
TEST(BackgroundWriter, UnthreadedRunsJobsInsideSubmit) {
  sph::BackgroundWriter w(false);
  const auto caller = std::this_thread::get_id();
  bool same_thread = false;
  w.submit([&] { same_thread = std::this_thread::get_id() == caller; });
  EXPECT_TRUE(same_thread);
  EXPECT_EQ(w.completed(), 1u);
  EXPECT_THROW(w.submit([] { throw std::runtime_error("x"); }), std::runtime_error);
}

// Frames written through the writer's thread are the frames write_frame writes directly.
TEST_F(OutputTest, FramesWrittenInTheBackgroundReadBackTheSame) {
  std::vector<FrameSnapshot> frames;
  for (int k = 0; k < 5; ++k) frames.push_back(random_frame(k, 0.1 * k, 10 * k, 300 + 7 * k, true, true, 17 + k));
  {
    OutputWriter out(m_out.string(), "");
    sph::BackgroundWriter w(true, 2);
    for (const auto& f : frames) {
      auto copy = std::make_shared<const FrameSnapshot>(f);
      w.submit([&out, copy] { out.write_frame(*copy); });
    }
    w.wait();
  }
  for (const auto& f : frames) {
    char name[32];
    std::snprintf(name, sizeof name, "%06lld.h5", (long long)f.frame);
    const FrameSnapshot g = sph::read_frame((m_out / "frames" / name).string());
    // Bit for bit (random_frame puts NaN and infinities in, which == would reject).
    auto same = [](const auto& x, const auto& y) {
      return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0;
    };
    EXPECT_TRUE(same(g.position, f.position)) << name;
    EXPECT_TRUE(same(g.velocity, f.velocity)) << name;
    EXPECT_TRUE(same(g.density, f.density)) << name;
    EXPECT_TRUE(same(g.id, f.id)) << name;
    EXPECT_TRUE(same(g.state, f.state)) << name;
    EXPECT_TRUE(same(g.blend, f.blend)) << name;
  }
  EXPECT_EQ(count_of(slurp(m_out / "fluid.xdmf"), "<Grid Name=\"frame_"), frames.size());
  EXPECT_TRUE(tmp_files_under(m_out).empty());
}

}  // namespace
