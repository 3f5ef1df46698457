// The ablation benchmark (bench/ablation, issue 7): the quality measures on synthetic cases
// with known answers, and the tool on the reduced list bench/configs/ci_smoke.txt (CPU).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <set>
#include <string>
#include <vector>

#include <sys/wait.h>

#include "bench/ablation_quality.h"
#include "render/fluid_renderer.h"

#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>

namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> rect(int W, int H, int x0, int y0, int x1, int y1) {
  std::vector<uint8_t> m(size_t(W) * H, 0);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) m[size_t(y) * W + x] = 1;
  return m;
}

}  // namespace

TEST(AblationQuality, IouOfIdenticalShiftedAndDisjointMasks) {
  const int W = 200, H = 100;
  const auto a = rect(W, H, 20, 10, 80, 60);  // 60 x 50
  EXPECT_DOUBLE_EQ(ablation::silhouette_iou(a, a), 1.0);
  for (int d : {1, 7, 30, 59}) {  // shifted by d pixels along x: (60 - d) / (60 + d)
    const auto b = rect(W, H, 20 + d, 10, 80 + d, 60);
    EXPECT_NEAR(ablation::silhouette_iou(a, b), (60.0 - d) / (60.0 + d), 1e-12) << d;
  }
  EXPECT_DOUBLE_EQ(ablation::silhouette_iou(a, rect(W, H, 120, 10, 180, 60)), 0.0);
  EXPECT_DOUBLE_EQ(ablation::silhouette_iou(rect(W, H, 0, 0, 0, 0), rect(W, H, 0, 0, 0, 0)), 1.0);
}

TEST(AblationQuality, DepthDifferenceOverUnionAndIntersection) {
  const int W = 10, H = 1;
  const auto sa = rect(W, H, 0, 0, 6, 1), sb = rect(W, H, 2, 0, 8, 1);  // overlap: pixels 2..5
  std::vector<float> za(W, 0.f), zb(W, 0.f), bg(W, 10.f);
  for (int x = 0; x < 6; ++x) za[x] = 2.0f;
  for (int x = 2; x < 8; ++x) zb[x] = 2.5f;
  bg[7] = 0.f;  // this ray leaves the scene: the pixel is skipped in the union
  const auto d = ablation::depth_difference(za, sa, zb, sb, bg);
  EXPECT_EQ(d.intersection_pixels, 4);
  EXPECT_NEAR(d.intersection_mad, 0.5, 1e-6);
  // union: 0,1 |2 - 10| = 8; 2..5: 0.5; 6: |10 - 2.5| = 7.5; 7 skipped
  EXPECT_EQ(d.union_pixels, 7);
  EXPECT_NEAR(d.union_mad, (8 + 8 + 4 * 0.5 + 7.5) / 7.0, 1e-6);
}

TEST(AblationQuality, FineShareAndBoxExitDepth) {
  const int W = 4, H = 1;
  const std::vector<uint8_t> sil{1, 1, 1, 0};
  const std::vector<float> all{1.f, 2.f, 3.f, 0.f}, fine{1.f, 2.5f, 0.f, 0.f};
  EXPECT_NEAR(ablation::fine_share(all, sil, fine), 1.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(ablation::fine_share(all, std::vector<uint8_t>(4, 0), fine), 0.0);
  // Looking down -z from z = 3 at the unit cube: the centre ray leaves it at z = 0, depth 3.
  sph::CameraState cam;
  cam.eye = {0.5, 0.5, 3.0};
  cam.target = {0.5, 0.5, 0.0};
  cam.up = {0, 1, 0};
  cam.fov_y_deg = 10;
  const auto z = ablation::box_exit_depth(cam, 11, 11, {0, 0, 0}, {1, 1, 1});
  EXPECT_NEAR(z[5 * 11 + 5], 3.0, 1e-5);
  cam.fov_y_deg = 120;  // the corner rays miss the cube: 0
  EXPECT_EQ(ablation::box_exit_depth(cam, 11, 11, {0, 0, 0}, {1, 1, 1})[0], 0.f);
}

// A rendered sphere shifted sideways against the analytic IoU of two equal discs.
TEST(AblationQuality, RenderedSphereShiftGivesTheAnalyticIou) {
  render::FluidRenderSettings s;
  s.width = 400;
  s.height = 400;
  s.smoothing_iterations = 0;
  render::FluidRenderer r(s);
  sph::CameraState cam;
  cam.eye = {0, 0, 10};
  cam.target = {0, 0, 0};
  cam.fov_y_deg = 20;
  cam.width = cam.height = 400;
  const float rad = 0.5f;
  const float p0[3] = {0, 0, 0};
  r.render(p0, &rad, nullptr, 1, cam);
  const auto a = r.silhouette();
  double area = 0;
  for (auto v : a) area += v;
  const double R = std::sqrt(area / M_PI);  // disc radius in pixels
  const double px_per_m = 200.0 / std::tan(10.0 * M_PI / 180.0) / 10.0;
  for (double dx : {0.1, 0.3, 0.6}) {
    const float p1[3] = {float(dx), 0, 0};
    r.render(p1, &rad, nullptr, 1, cam);
    const double d = dx * px_per_m;  // centre shift in pixels (sphere in the image centre)
    const double lens = 2 * R * R * std::acos(d / (2 * R)) - 0.5 * d * std::sqrt(4 * R * R - d * d);
    const double iou = lens / (2 * M_PI * R * R - lens);
    EXPECT_NEAR(ablation::silhouette_iou(a, r.silhouette()), iou, 0.01) << "shift " << dx << " m";
  }
}

#if defined(ABLATION_BIN) && defined(SPINDRIFT_BIN)
namespace {

using Row = std::map<std::string, std::string>;

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool q = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (q) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
      else if (c == '"') q = false;
      else cur += c;
    } else if (c == '"') q = true;
    else if (c == ',') out.push_back(cur), cur.clear();
    else cur += c;
  }
  out.push_back(cur);
  return out;
}

std::vector<Row> read_csv(const fs::path& p, std::vector<std::string>* header = nullptr) {
  std::ifstream f(p);
  std::string line;
  std::vector<Row> rows;
  if (!std::getline(f, line)) return rows;
  const auto h = split_csv_line(line);
  if (header) *header = h;
  while (std::getline(f, line)) {
    const auto v = split_csv_line(line);
    Row r;
    for (size_t k = 0; k < h.size() && k < v.size(); ++k) r[h[k]] = v[k];
    rows.push_back(r);
  }
  return rows;
}

double num(const Row& r, const std::string& k) {
  auto it = r.find(k);
  if (it == r.end() || it->second.empty()) return NAN;
  return std::stod(it->second);
}

}  // namespace

TEST(AblationTool, ReducedListOnTheCpu) {
  const fs::path out = fs::temp_directory_path() / ("spindrift_test_ablation_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string list = std::string(SPINDRIFT_SOURCE_DIR) + "/bench/configs/ci_smoke.txt";
  const std::string cmd = std::string(ABLATION_BIN) + " --configs " + list +
                          " --backend cpu --end 0.03 --times 0.015,0.03 --width 240 --height 135 --out " +
                          out.string() + " > " + (out.string() + ".log") + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::vector<std::string> header;
  const auto rows = read_csv(out / "ablation.csv", &header);
  for (const char* c : {"name", "status", "wall_s", "ms_per_step", "particle_steps_per_s", "final_level0",
                        "final_level1", "peak_level1", "splits", "merges", "peak_device_bytes", "iou_0.015",
                        "iou_0.03", "depth_mad_union_m_0.03", "fine_share_0.03", "front_diff_m_0.03"})
    EXPECT_NE(std::find(header.begin(), header.end(), c), header.end()) << "column " << c;
  std::map<std::string, Row> by;
  for (const auto& r : rows) by[r.at("name")] = r;
  ASSERT_EQ(by.size(), 5u);
  for (const char* n : {"fine", "fine_again", "coarse", "adaptive"}) {
    const Row& r = by[n];
    ASSERT_EQ(r.at("status"), "ok") << n;
    EXPECT_GT(num(r, "wall_s"), 0) << n;
    EXPECT_NEAR(num(r, "sim_s"), 0.03, num(r, "dt") + 1e-9) << n;
    EXPECT_NEAR(num(r, "ms_per_step"), 1e3 * num(r, "wall_s") / num(r, "steps"), 1e-3 * num(r, "ms_per_step")) << n;
    // counts agree with the configuration's own stats.csv (last row)
    const auto st = read_csv(out / "configs" / n / "stats.csv");
    ASSERT_FALSE(st.empty());
    EXPECT_EQ(num(r, "final_level0"), num(st.back(), "level0")) << n;
    EXPECT_EQ(num(r, "final_level1"), num(st.back(), "level1")) << n;
    EXPECT_EQ(num(r, "splits"), num(st.back(), "splits")) << n;
    EXPECT_EQ(num(r, "final_particles"), num(st.back(), "particles")) << n;
    EXPECT_TRUE(fs::exists(out / "configs" / n / "frames")) << n;
  }
  // An identical second run of the reference (its own run and renders, compared with the
  // reference's): IoU 1, no depth or front difference. (The reference's own row compares
  // it with itself, so it is not asserted.)
  for (const char* t : {"0.015", "0.03"}) {
    EXPECT_DOUBLE_EQ(num(by["fine_again"], std::string("iou_") + t), 1.0);
    EXPECT_DOUBLE_EQ(num(by["fine_again"], std::string("depth_mad_union_m_") + t), 0.0);
    EXPECT_DOUBLE_EQ(num(by["fine_again"], std::string("fine_share_") + t), 1.0);
    EXPECT_DOUBLE_EQ(num(by["fine_again"], std::string("front_diff_m_") + t), 0.0);
  }
  EXPECT_EQ(num(by["fine"], "final_particles"), 4000);
  // Coarse particles: a different silhouette, no fine surface, a depth difference.
  EXPECT_LT(num(by["coarse"], "iou_0.03"), 0.999);
  EXPECT_GT(num(by["coarse"], "iou_0.03"), 0.5);
  EXPECT_GT(num(by["coarse"], "depth_mad_union_m_0.03"), 0.0);
  EXPECT_EQ(num(by["coarse"], "fine_share_0.03"), 0.0);
  EXPECT_EQ(num(by["coarse"], "final_particles"), 500);
  // Speed is the benchmark's business, not the test's (a loaded machine can make any
  // run slow): the coarse run has 16 times less work (8 times fewer particles, twice the
  // step), which is what makes it faster.
  EXPECT_LT(num(by["coarse"], "steps") * num(by["coarse"], "final_particles") * 8,
            num(by["fine"], "steps") * num(by["fine"], "final_particles"));
  // Adaptive: surface particles split into fine ones, which then cover most of what is seen.
  EXPECT_GT(num(by["adaptive"], "splits"), 0);
  EXPECT_EQ(num(by["adaptive"], "final_level1"), 8 * num(by["adaptive"], "splits") - 8 * num(by["adaptive"], "merges"));
  EXPECT_GT(num(by["adaptive"], "fine_share_0.03"), 0.5);
  // The peak is sampled per frame: at least the final count, at most every child made.
  EXPECT_GE(num(by["adaptive"], "peak_level1"), num(by["adaptive"], "final_level1"));
  EXPECT_LE(num(by["adaptive"], "peak_level1"), 8 * num(by["adaptive"], "splits"));
  // An unknown strategy id: a row, not a crash.
  EXPECT_EQ(by["no_such"].at("status").rfind("unavailable:", 0), 0u) << by["no_such"].at("status");
  EXPECT_NE(by["no_such"].at("status").find("no_such_blending"), std::string::npos);
  EXPECT_TRUE(by["no_such"].at("wall_s").empty());
  // The pictures: PNGs that decode.
  for (const char* png : {"wall_vs_sim.png", "frames_grid.png"}) {
    int w = 0, h = 0, c = 0;
    unsigned char* img = stbi_load((out / png).string().c_str(), &w, &h, &c, 4);
    ASSERT_NE(img, nullptr) << png;
    EXPECT_GT(w, 100) << png;
    EXPECT_GT(h, 100) << png;
    stbi_image_free(img);
  }
  // The tool's own loop against `spindrift run` of the same configuration: the same front.
  const fs::path cli = out / "cli_coarse";
  const std::string run = std::string(SPINDRIFT_BIN) + " run " + SPINDRIFT_SOURCE_DIR +
                          "/scenes/tests/dam_break_small.toml --backend cpu --progress none --end 0.03 "
                          "--set resolution.spacing=0.02 --out " + cli.string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(run.c_str()), 0) << run;
  const auto a = read_csv(out / "configs" / "coarse" / "probes.csv"), b = read_csv(cli / "probes.csv");
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_DOUBLE_EQ(num(a.back(), "time"), num(b.back(), "time"));
  EXPECT_NEAR(num(a.back(), "front"), num(b.back(), "front"), 1e-9);

  // --reference-from: the reference as the first run stored it (its numbers, its frames
  // rendered again) gives the coarse run the same quality columns, and the reference's row
  // its stored timings; a run that differs from the stored one (--end) is refused.
  const fs::path again = out.string() + "_again";
  const std::string base = std::string(ABLATION_BIN) + " --configs " + list +
                           " --backend cpu --times 0.015,0.03 --width 240 --height 135 --only coarse "
                           "--reference-from " + out.string() + " --out " + again.string();
  const std::string log2 = again.string() + ".log";
  ASSERT_EQ(std::system((base + " --end 0.03 > " + log2 + " 2>&1").c_str()), 0) << base;
  std::map<std::string, Row> by2;
  for (const auto& r : read_csv(again / "ablation.csv")) by2[r.at("name")] = r;
  ASSERT_EQ(by2.size(), 2u);
  EXPECT_EQ(by2["fine"].at("wall_s"), by["fine"].at("wall_s"));
  EXPECT_EQ(by2["fine"].at("final_particles"), by["fine"].at("final_particles"));
  for (const char* c : {"iou_0.015", "iou_0.03", "depth_mad_union_m_0.03", "depth_mad_both_m_0.03", "fine_share_0.03",
                        "front_diff_m_0.015", "front_diff_m_0.03", "final_particles", "steps"})
    EXPECT_EQ(by2["coarse"].at(c), by["coarse"].at(c)) << c;
  EXPECT_TRUE(fs::exists(again / "frames_grid.png"));
  EXPECT_NE(std::system((base + " --end 0.04 > " + log2 + " 2>&1").c_str()), 0);
  {
    std::ifstream f(log2);
    const std::string log((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_NE(log.find("ran with --end '0.03', this run has '0.04'"), std::string::npos) << log;
  }
  fs::remove_all(again);
  fs::remove(log2);
  fs::remove_all(out);
  fs::remove(out.string() + ".log");
}

// --only picks configurations by name: a name that holds a comma (as the quality sweep's
// "di=20,ok") whole, others comma separated or in --only options of their own; the
// reference always runs; an unknown name is an error naming it.
TEST(AblationTool, OnlyPicksNamesThatHoldCommas) {
  const fs::path dir = fs::temp_directory_path() / ("spindrift_test_only_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scene = std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml";
  const fs::path list = dir / "list.txt";
  {
    std::ofstream f(list);
    f << "reference ref\n";
    for (const char* n : {"ref", "a,b", "a", "b", "c"}) f << n << "  " << scene << "  resolution.spacing=0.02\n";
  }
  const auto names = [&](const std::string& only, int* rc) {
    const fs::path out = dir / "out";
    fs::remove_all(out);
    const std::string cmd = std::string(ABLATION_BIN) + " --configs " + list.string() +
                            " --backend cpu --end 0.004 --times 0.004 --no-quality --out " + out.string() + " " +
                            only + " > " + (dir / "log.txt").string() + " 2>&1";
    *rc = std::system(cmd.c_str());
    std::set<std::string> got;
    if (*rc == 0)
      for (const auto& r : read_csv(out / "ablation.csv")) got.insert(r.at("name"));
    return got;
  };
  int rc = 0;
  EXPECT_EQ(names("--only a,b", &rc), (std::set<std::string>{"ref", "a,b"}));
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(names("--only b,c", &rc), (std::set<std::string>{"ref", "b", "c"}));
  EXPECT_EQ(names("--only c --only a,b", &rc), (std::set<std::string>{"ref", "c", "a,b"}));
  EXPECT_TRUE(names("--only c,nope", &rc).empty());
  EXPECT_NE(rc, 0);
  std::ifstream f(dir / "log.txt");
  const std::string log((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("no configuration 'nope'"), std::string::npos) << log;
  fs::remove_all(dir);
}

// --check loads every row (scene, overrides, strategies, world) without a step, so a list
// is known to run before device time is spent on it. Every list shipped in bench/configs
// must load: a renamed key or strategy would otherwise show only on the GPU machine. The
// smoke list's no_such row is the one row that must not, and a row with a misspelled key
// is named with its line and key.
TEST(AblationTool, CheckLoadsEveryShippedListAndNamesTheRowThatWouldNotRun) {
  const fs::path dir = fs::temp_directory_path() / ("spindrift_test_ablation_check_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto check = [&](const std::string& list, std::string* log) {
    const fs::path lp = dir / "log.txt";
    const std::string cmd = std::string(ABLATION_BIN) + " --configs " + list + " --check --backend cpu --out " +
                            (dir / "out").string() + " > " + lp.string() + " 2>&1";
    const int st = std::system(cmd.c_str());
    std::ifstream f(lp);
    log->assign((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  };
  int lists = 0;
  for (const auto& e : fs::directory_iterator(fs::path(SPINDRIFT_SOURCE_DIR) / "bench" / "configs")) {
    if (e.path().extension() != ".txt") continue;
    ++lists;
    std::string log;
    const int rc = check(e.path().string(), &log);
    if (e.path().filename() == "ci_smoke.txt") {
      EXPECT_EQ(rc, 2) << log;
      EXPECT_NE(log.find("no_such: unavailable: "), std::string::npos) << log;
      EXPECT_NE(log.find(", 1 would not run"), std::string::npos) << log;
    } else {
      EXPECT_EQ(rc, 0) << e.path() << "\n" << log;
      EXPECT_NE(log.find(", 0 would not run"), std::string::npos) << log;
    }
    EXPECT_EQ(log.find("invalid: "), std::string::npos) << e.path() << "\n" << log;
  }
  EXPECT_GE(lists, 2);
  const std::string scene = std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/tests/dam_break_small.toml";
  const fs::path list = dir / "typo.txt";
  {
    std::ofstream f(list);
    f << "reference ref\n";
    f << "ref    " << scene << "  resolution.spacing=0.02\n";
    f << "# a comment line\n";
    f << "typo   " << scene << "  resolution.spacing=0.02 adaptivity.split_clearence=0.5\n";
  }
  std::string log;
  EXPECT_EQ(check(list.string(), &log), 2) << log;
  EXPECT_NE(log.find(list.string() + ":2: ref: ok: "), std::string::npos) << log;
  EXPECT_NE(log.find(list.string() + ":4: typo: invalid: "), std::string::npos) << log;
  EXPECT_NE(log.find("split_clearence"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir / "out")) << "--check wrote output";
  fs::remove_all(dir);
}
#endif
