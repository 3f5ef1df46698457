// The command-line program on bad input: exit code 2 and a message naming the key,
// never a crash; --version and a good run exit 0.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/run_shell.h"

namespace {
using spindrift_test::Result;
using spindrift_test::run;
using spindrift_test::run_shell;
std::string scene(const std::string& rel) { return std::string(SPINDRIFT_SOURCE_DIR) + "/" + rel; }
std::string write_tmp(const std::string& name, const std::string& text) {
  auto p = std::filesystem::temp_directory_path() / ("spindrift_cli_" + name + ".toml");
  std::ofstream(p) << text;
  return p.string();
}
const char* kMinimal = R"([domain]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
[resolution]
spacing = 0.02
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]
)";
}  // namespace

TEST(Cli, VersionAndHelp) {
  auto r = run("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("spindrift"), std::string::npos);
  EXPECT_EQ(run("run --help").code, 0);
}

TEST(Cli, UnknownKeyIsExitCode2WithSuggestion) {
  std::string p = write_tmp("unknown", std::string(kMinimal) + "[physics]\nrho00 = 1000.0\n");
  auto r = run("run " + p + " --backend cpu --out /tmp/spindrift_cli_out --progress none");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("rho00"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("rho0"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(":10"), std::string::npos) << "line number expected: " << r.out;
}

TEST(Cli, WrongTypeAndImpossibleValues) {
  std::string p = write_tmp("type", std::string(kMinimal) + "[time]\nend = \"long\"\n");
  auto r = run("run " + p + " --backend cpu --out /tmp/spindrift_cli_out --progress none");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("time.end"), std::string::npos) << r.out;
  r = run("run " + scene("scenes/tests/dam_break_small.toml") +
          " --backend cpu --out /tmp/spindrift_cli_out --progress none --set resolution.spacing=-1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("resolution.spacing"), std::string::npos) << r.out;
  r = run("run " + scene("scenes/tests/dam_break_small.toml") +
          " --backend cpu --out /tmp/spindrift_cli_out --progress none --set time.dt=0.01");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("time.dt"), std::string::npos) << r.out;
  r = run("run " + scene("scenes/tests/dam_break_small.toml") +
          " --backend cpu --out /tmp/spindrift_cli_out --progress none --set fluid[0].max=[2.0,0.2,0.1]");
  EXPECT_EQ(r.code, 2) << r.out;
}

TEST(Cli, MissingFileBadOptionsAndMalformedToml) {
  auto r = run("run /nonexistent/scene.toml --backend cpu");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("/nonexistent/scene.toml"), std::string::npos) << r.out;
  EXPECT_EQ(run("run " + scene("scenes/tests/dam_break_small.toml") + " --backend gpu").code, 2);
  // An end time that is not positive, or shorter than one step, would run nothing.
  r = run("run " + scene("scenes/tests/dam_break_small.toml") + " --backend cpu --progress none --end -5");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--end"), std::string::npos) << r.out;
  r = run("run " + scene("scenes/tests/dam_break_small.toml") +
          " --backend cpu --progress none --out /tmp/spindrift_cli_out --end 1e-9");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--end 1e-09 is shorter than one time step"), std::string::npos) << r.out;
  std::string p = write_tmp("syntax", "[domain\nmin = [0,0,0]\n");
  r = run("run " + p + " --backend cpu");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find(p), std::string::npos) << r.out;
}

// A domain far larger than its fluid is refused at once, naming what to change: by its
// grid cells before any particle is made (a 65 m cube at 4 cm cells, 4.4e9 cells, which
// wrapped to a small count in 32 bits before), or by its wall particles before the walls
// are sampled (a 40 m cube, 1e9 cells, would need about 2,600 million boundary particles at 5 mm).
TEST(Cli, HugeDomainsAreRefusedBeforeTheirWallsAreSampled) {
  auto huge = [](double edge, double ratio) {
    return "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [" + std::to_string(edge) + ", " + std::to_string(edge) + ", " +
           std::to_string(edge) + "]\n[resolution]\nspacing = 0.02\nboundary_spacing_ratio = " +
           std::to_string(ratio) + "\n[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.2, 0.2, 0.2]\n";
  };
  auto r = run("run " + write_tmp("huge_cells", huge(65.0, 1.0)) +
               " --backend cpu --out /tmp/spindrift_cli_out --progress none --set performance.cells_per_h=1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("grid cells; shrink [domain] or raise resolution.spacing"), std::string::npos) << r.out;
  // with finer search cells the advice names them too
  r = run("run " + write_tmp("huge_cells", huge(65.0, 1.0)) +
          " --backend cpu --out /tmp/spindrift_cli_out --progress none --set performance.cells_per_h=2");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("or lower performance.cells_per_h (2 now)"), std::string::npos) << r.out;
  // (cells of h: with the default h / 2 the 40 m cube's 8.2e9 cells are refused first)
  r = run("run " + write_tmp("huge_walls", huge(40.0, 0.25)) +
          " --backend cpu --out /tmp/spindrift_cli_out --progress none --set performance.cells_per_h=1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("million boundary particles"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("resolution.boundary_spacing_ratio"), std::string::npos) << r.out;
}

TEST(Cli, ShortRunWritesOutput) {
  std::string out = (std::filesystem::temp_directory_path() / "spindrift_cli_run").string();
  std::filesystem::remove_all(out);
  auto r = run("run " + scene("scenes/tests/dam_break_small.toml") + " --backend cpu --out " + out +
               " --progress lines --end 0.0195");  // 48.3 steps: ends at 0.0194 s
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("ms/step"), std::string::npos);
  // The run ends at the whole step nearest --end; the progress of a finished run reads 100%.
  EXPECT_NE(r.out.find("progress 100%"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(out + "/fluid.xdmf"));
  EXPECT_TRUE(std::filesystem::exists(out + "/frames/000000.h5"));
  EXPECT_TRUE(std::filesystem::exists(out + "/static.h5"));
  EXPECT_TRUE(std::filesystem::exists(out + "/scene.resolved.toml"));
  EXPECT_TRUE(std::filesystem::exists(out + "/probes.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/stats.csv"));
}

TEST(Cli, CtrlCStopsAfterTheCurrentFrameWithExitCode130) {
  std::string out = (std::filesystem::temp_directory_path() / "spindrift_cli_sigint").string();
  std::filesystem::remove_all(out);
  // SIGINT once the second frame exists (not after a fixed delay, which a loaded CI machine can
  // spend before the run loop starts); the shell returns the program's exit code.
  std::string cmd = std::string(SPINDRIFT_BIN) + " run " + scene("scenes/tests/dam_break_small.toml") +
                    " --backend cpu --progress none --end 60 --out " + out + " 2>&1 & pid=$!; " +
                    "for i in $(seq 1200); do [ -f " + out + "/frames/000001.h5 ] && break; sleep 0.1; done; " +
                    "kill -INT $pid; wait $pid";
  Result r = run_shell(cmd);
  EXPECT_EQ(r.code, 130) << r.out;
  EXPECT_NE(r.out.find("interrupted"), std::string::npos) << r.out;
  // Every frame listed in the XDMF index exists.
  std::ifstream x(out + "/fluid.xdmf");
  std::string xml((std::istreambuf_iterator<char>(x)), std::istreambuf_iterator<char>());
  EXPECT_NE(xml.find("</Xdmf>"), std::string::npos);
  size_t frames = 0;
  for (const auto& e : std::filesystem::directory_iterator(out + "/frames")) frames += e.path().extension() == ".h5";
  EXPECT_GT(frames, 1u);
}
