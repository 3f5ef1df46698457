// Scene loading: every key typed and range-checked, then the geometry and the acoustic
// CFL bound, so that a bad scene fails at load time with file:line instead of blowing
// up (or silently doing the wrong thing) a thousand steps into a run.
#include "core/config/scene.h"
#include "core/physics/kernels.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>

#include "core/base/error.h"

namespace sph {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kGeomTol = 1e-9;           // metres; file coordinates are decimal
const char* const kAxis = "xyz";

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// Three significant digits, enough to compare magnitudes in a message.
std::string num3(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

std::string vec_str(const Vec3d& v) { return "[" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + "]"; }

Vec3d to_vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

Vec3d vec3(const Params& p, const std::string& key, const Vec3d& def) {
  return to_vec3(p.get_vec(key, 3, std::vector<double>(def.begin(), def.end())));
}

Vec3d vec3_required(const Params& p, const std::string& key) {
  if (!p.has(key))
    throw ConfigError(p.loc().str() + ": key '" + p.key_path(key) + "' is required (a [x, y, z] array in metres)");
  return to_vec3(p.get_vec(key, 3));
}

// An absent optional table reads as an empty one, so every key gets its default.
Params section(const Params& root, const std::string& key) {
  if (auto t = root.opt_table(key)) return *t;
  auto empty = std::make_shared<ParamNode>();
  empty->value = ParamTable{};
  empty->loc = SourceLoc{root.file(), 0, 0};
  return Params(empty, root.key_path(key), root.file());
}

// An optional key without a default. Calling the getter on the absent key still
// registers its name, so finish() can suggest it for a misspelling.
std::optional<double> opt_double_in(const Params& p, const std::string& key, double min, double max,
                                    bool min_open, bool max_open) {
  if (!p.has(key)) {
    p.get_double(key, 0.0);
    return std::nullopt;
  }
  return p.get_double_in(key, std::nullopt, min, max, min_open, max_open);
}

const ParamNode* child(const Params& p, const std::string& key) {
  if (!p.has(key)) return nullptr;
  return std::get<ParamTable>(p.node()->value).at(key).get();
}

std::string file_stem(const std::string& path) {
  std::string s = std::filesystem::path(path).stem().string();
  return s.empty() ? "scene" : s;
}

bool valid_identifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (unsigned char c : s)
    if (!(std::isalnum(c) || c == '_')) return false;
  return true;
}

void check_inside_domain(const Params& p, const SceneConfig& sc, const Vec3d& lo, const Vec3d& hi,
                         const std::string& what, const std::string& lo_key, const std::string& hi_key) {
  for (int a = 0; a < 3; ++a) {
    if (lo[a] < sc.domain_min[a] - kGeomTol)
      p.fail(lo_key, what + " reaches outside the domain: min." + kAxis[a] + " = " + num(lo[a]) + " < domain.min." +
                         kAxis[a] + " = " + num(sc.domain_min[a]));
    if (hi[a] > sc.domain_max[a] + kGeomTol)
      p.fail(hi_key, what + " reaches outside the domain: max." + kAxis[a] + " = " + num(hi[a]) + " > domain.max." +
                         kAxis[a] + " = " + num(sc.domain_max[a]));
  }
}

void check_max_above_min(const Params& p, const Vec3d& lo, const Vec3d& hi, const std::string& what) {
  for (int a = 0; a < 3; ++a)
    if (!(hi[a] > lo[a]))
      p.fail("max", what + " needs max > min on every axis, but max." + kAxis[a] + " = " + num(hi[a]) + " <= min." +
                        kAxis[a] + " = " + num(lo[a]));
}

bool overlaps(const FluidBlock& f, const Obstacle& o, int up) {
  if (o.type == Obstacle::Type::Box) {
    for (int a = 0; a < 3; ++a)
      if (!(f.min[a] < o.max[a] - kGeomTol && o.min[a] < f.max[a] - kGeomTol)) return false;
    return true;
  }
  double top = o.base[up] + o.height;
  if (!(f.min[up] < top - kGeomTol && o.base[up] < f.max[up] - kGeomTol)) return false;
  double d2 = 0.0;
  for (int a = 0; a < 3; ++a) {
    if (a == up) continue;
    double c = std::clamp(o.base[a], f.min[a], f.max[a]);
    d2 += (o.base[a] - c) * (o.base[a] - c);
  }
  return std::sqrt(d2) < o.radius - kGeomTol;
}

// --- sections -------------------------------------------------------------------------

void read_domain(const Params& root, SceneConfig& sc) {
  Params d = root.table("domain");
  sc.domain_min = vec3_required(d, "min");
  sc.domain_max = vec3_required(d, "max");
  for (int a = 0; a < 3; ++a)
    if (!(sc.domain_max[a] > sc.domain_min[a]))
      d.fail("max", std::string("the domain needs max > min on every axis, but max.") + kAxis[a] + " = " +
                        num(sc.domain_max[a]) + " <= min." + kAxis[a] + " = " + num(sc.domain_min[a]));
  sc.open_top = d.get_bool("open_top", true);
}

// A lane count: a power of two up to 32, at least min (0 or 1); `other` names the value
// besides them ("\"auto\"", "0 (off)") for the message.
int lanes_in(const Params& p, const std::string& key, std::optional<int64_t> def, int64_t min,
             const std::string& other) {
  const int64_t lanes = p.get_int_in(key, def, min, 32);
  if (lanes & (lanes - 1))
    p.fail(key, "must be " + other + " or one of 1, 2, 4, 8, 16, 32, not " + std::to_string(lanes));
  return int(lanes);
}

// Whether `key` holds the string "auto"; any other string fails with "must be <allowed>,
// not ...". Absent or not a string: false, and the caller reads the value (or keeps its default).
bool is_auto(const Params& p, const std::string& key, const std::string& allowed) {
  if (!p.has(key) || !p.is_string(key)) return false;
  const std::string v = p.get_string(key);
  if (v != "auto") p.fail(key, "must be " + allowed + ", not \"" + v + "\"");
  return true;
}

// Tuning that changes speed, not results beyond rounding (docs/ARCHITECTURE.md).
void read_performance(const Params& root, SceneConfig& sc) {
  Params p = section(root, "performance");
  // lanes_per_particle: 1, 2, 4, 8, 16 or 32 threads per particle, or "auto" (0 here):
  // as many as keep the live particles times lanes within what the GPU holds at once.
  if (is_auto(p, "lanes_per_particle", "\"auto\" or one of 1, 2, 4, 8, 16, 32"))
    sc.lanes_per_particle = 0;
  else if (p.has("lanes_per_particle"))
    sc.lanes_per_particle = lanes_in(p, "lanes_per_particle", std::nullopt, 1, "\"auto\"");
  // Level-0 search cells of h_L / cells_per_h: 1 is the classic 27-cell search, 2 and 3
  // visit fewer candidates per neighbour in more rows (docs/benchmarks.md has the timings);
  // 2 is the default (SceneConfig::cells_per_h).
  sc.cells_per_h = int(p.get_int_in("cells_per_h", sc.cells_per_h, 1, 3));
  // heavy_lanes: adaptive worlds only; the coarse particles next to fine ones (about twice
  // the neighbours of the others) get this many lanes in launches of their own.
  // 0 keeps one launch for every particle.
  sc.heavy_lanes = lanes_in(p, "heavy_lanes", sc.heavy_lanes, 0, "0 (off)");
  // substep_lanes: the second steps of adaptivity.multi_rate; "auto" (0 here) or 1-32.
  if (is_auto(p, "substep_lanes", "\"auto\" or one of 1, 2, 4, 8, 16, 32"))
    sc.substep_lanes = 0;
  else if (p.has("substep_lanes"))
    sc.substep_lanes = lanes_in(p, "substep_lanes", std::nullopt, 1, "\"auto\"");
  // cuda_graphs: on the CUDA backend, record a step once as a CUDA graph and replay it on
  // the steps that make no split/merge decision (World::step). The CPU backend emulates
  // the graphs (CpuExec: recorded closures), the same results without a speed-up.
  // "auto" (the default, -1 here): on for the CUDA backend, off on the CPU backend.
  if (is_auto(p, "cuda_graphs", "true, false or \"auto\""))
    sc.cuda_graphs = -1;
  else if (p.has("cuda_graphs"))
    sc.cuda_graphs = p.get_bool("cuda_graphs", false) ? 1 : 0;
  // fuse_integrate: on steps where nothing runs between the forces and the integration,
  // integrate each particle at the end of its forces pass (the same arithmetic, one pass
  // fewer). false keeps the two passes (for timing them apart).
  sc.fuse_integrate = p.get_bool("fuse_integrate", sc.fuse_integrate);
  // sort: how the particles are put in cell order each step. "radix" sorts the cell keys
  // with CUB's radix sort; "counting" places each particle at its cell's offset plus the
  // rank its atomic count returned, then orders each cell by index (CountingPlacePass,
  // core/physics/sph_passes.h). Both give the same order, so the same results bit for bit.
  // "auto" (the default): counting on the CUDA backend, radix on the CPU backend.
  if (p.has("sort")) {
    const std::string v = p.get_enum("sort", {"auto", "radix", "counting"});
    sc.counting_sort = v == "auto" ? -1 : v == "counting" ? 1 : 0;
  }
  // neighbor_list: the density pass keeps up to this many neighbours per particle for the
  // force pass (0 = off). Same neighbours in the same order, so the same results bit for
  // bit; 4 bytes per slot and particle of capacity.
  // "auto" (the default, -1 here): 64 slots on the CPU backend; on the CUDA backend the
  // row bits where they apply, else 32 slots per lane for worlds of several lanes per
  // particle (16-24 where 32 would pass 256 MiB; bench/RESULTS.md, 39th session), else off
  // (SceneConfig::neighbor_list_slots, auto_list_slots_cuda).
  // "row_bits" (-2 here, SceneConfig::kNeighborRowBits): single-scale scenes, one lane per
  // particle: a bit per candidate of each row of the search, 28 B per particle that the
  // reorder's free scratch holds (core/physics/sph_passes.h, RowBitsView).
  if (p.has("neighbor_list") && p.is_string("neighbor_list")) {
    const std::string v = p.get_string("neighbor_list");
    if (v != "auto" && v != "row_bits")
      p.fail("neighbor_list", "must be \"auto\", \"row_bits\", 0 (off) or a number of slots in [8, 1024], not \"" +
                                  v + "\"");
    sc.neighbor_list = v == "auto" ? -1 : SceneConfig::kNeighborRowBits;
  } else if (p.has("neighbor_list")) {
    sc.neighbor_list = int(p.get_int_in("neighbor_list", 0, 0, 1024));
    if (sc.neighbor_list > 0 && sc.neighbor_list < 8)
      p.fail("neighbor_list", "must be \"auto\", \"row_bits\", 0 (off) or at least 8 slots (a settled particle "
                              "has about 30 neighbours), not " + std::to_string(sc.neighbor_list));
  }
  // staged_search: the density pass of a single-scale world over blocks of 256 particles
  // that copy the cells around them into shared memory once (core/neighbors/staged.h).
  // One thread per particle; off by default (slower on the H200, bench/RESULTS.md).
  // staged_capacity: candidates per block.
  sc.staged_search = p.get_bool("staged_search", sc.staged_search);
  // boundary_skip: no walk of the wall grid where no boundary particle is within reach
  // (BoundaryLevel::near); the same sums. false for timing the walk everywhere.
  sc.boundary_skip = p.get_bool("boundary_skip", sc.boundary_skip);
  // boundary_cells_per_h: wall grid cells of h_l / this (1 or 2): with 2 a particle next to
  // a wall visits fewer wall candidates in more rows; 8 times the wall grid's offsets.
  sc.boundary_cells_per_h = int(p.get_int_in("boundary_cells_per_h", sc.boundary_cells_per_h, 1, 2));
  sc.staged_capacity = int(p.get_int_in("staged_capacity", sc.staged_capacity, 256, 8192));
  // team_order: "auto" (last_first for adaptive worlds), "forward" or "last_first": the
  // density and force passes start from the first or from the last particle of the
  // sorted order (CUDA blocks start in index order; the results are the same bits).
  if (p.has("team_order")) {
    const std::string v = p.get_enum("team_order", {"auto", "forward", "last_first"});
    sc.team_order = v == "auto" ? -1 : v == "last_first" ? 1 : 0;
  }
  // team_groups: "auto", "none", "walls" (particles next to a wall first) or "neighbors" (those
  // with at least group_min_neighbors neighbours in the last density pass first): a
  // schedule of the density and force passes, the same results bit for bit.
  if (p.has("team_groups")) {
    const std::string v = p.get_enum("team_groups", {"auto", "none", "walls", "neighbors"});
    sc.team_groups = v == "auto" ? -1 : v == "walls" ? 1 : v == "neighbors" ? 2 : 0;
  }
  sc.group_min_neighbors = int(p.get_int_in("group_min_neighbors", sc.group_min_neighbors, 0, 100000));
  // lane_split: "candidates" (every T-th candidate of every row per lane), "rows" (every
  // T-th row per lane, whole) or "auto" (rows on the CUDA backend): how the lanes of a team
  // share a particle's search.
  if (p.has("lane_split")) {
    const std::string v = p.get_enum("lane_split", {"auto", "candidates", "rows"});
    sc.lane_split_rows = static_cast<signed char>(v == "auto" ? -1 : v == "rows" ? 1 : 0);
  }
  if (sc.staged_search && sc.lanes_per_particle > 1)
    p.fail("staged_search", "runs one thread per particle, but lanes_per_particle is " +
                                std::to_string(sc.lanes_per_particle) +
                                "; set lanes_per_particle = 1 or \"auto\", or staged_search = false");
  if (sc.neighbor_row_bits()) {
    const std::string why = sc.row_bits_conflict();
    if (!why.empty()) p.fail("neighbor_list", why);
  }
  // A particle's lanes share its slots ("auto" takes at most 8 lanes, which 8 slots serve).
  // "auto" slots (64 on the CPU backend, a multiple of the lanes on CUDA) serve any lanes.
  const int most_lanes = std::max(sc.lanes_per_particle, sc.heavy_lanes);
  if (sc.neighbor_list > 0 && sc.neighbor_list < most_lanes)
    p.fail("neighbor_list", std::to_string(sc.neighbor_list) + " slots leave some of the " + std::to_string(most_lanes) +
                                " lanes of a particle (lanes_per_particle, heavy_lanes) without one, so the list would "
                                "never be read; give at least " + std::to_string(most_lanes) + " slots");
}

void read_physics(const Params& ph, SceneConfig& sc) {
  sc.rho0 = ph.get_double_in("rho0", 1000.0, 0.0, kInf, true);
  sc.gamma = ph.get_double_in("gamma", 7.0, 1.0, 10.0);
  sc.viscosity = ph.get_double_in("viscosity", 5.0e-3, 0.0, kInf);
  sc.artificial_viscosity = ph.get_double_in("artificial_viscosity", 0.0, 0.0, 1.0);
  sc.cohesion = ph.get_double_in("cohesion", 0.0, 0.0, kInf);
  sc.gradient_correction = ph.get_bool("gradient_correction", true);
  {
    const std::string k = ph.get_enum("density_kernel", {"spiky", "poly6", "cubic_spline"}, std::string("spiky"));
    sc.density_kernel = k == "poly6" ? kDensityPoly6 : k == "cubic_spline" ? kDensityCubic : kDensitySpiky;
    // Eq. 6 (average of both kernels) or the larger support, for density and pressure of
    // mixed-scale pairs (kernels.h, kMixedLargerSupport); viscosity and cohesion keep Eq. 6.
    // "gather": own support for density, h_L for fine particles next to coarse ones (kMixedGather).
    const std::string mk =
        ph.get_enum("mixed_kernel", {"average", "larger_support", "gather"}, std::string("average"));
    if (mk == "larger_support") sc.density_kernel |= kMixedLargerSupport;
    if (mk == "gather") sc.density_kernel |= kMixedGather;
  }
  sc.gravity = vec3(ph, "gravity", {0.0, -9.81, 0.0});
  sc.up_axis = 1;
  double best = 0.0;
  for (int a = 0; a < 3; ++a)
    if (std::abs(sc.gravity[a]) > best) {
      best = std::abs(sc.gravity[a]);
      sc.up_axis = a;
    }
}

// Needs fluid_height(), so it runs after the fluid blocks are known.
void derive_sound_speed(const Params& ph, SceneConfig& sc) {
  auto c0 = opt_double_in(ph, "sound_speed", 0.0, kInf, true, false);
  auto B = opt_double_in(ph, "B", 0.0, kInf, true, false);
  if (c0 && B)
    ph.fail("B", "give at most one of physics.sound_speed and physics.B (B = rho0*c0^2/gamma ties them)");
  if (B) {
    sc.B = *B;
    sc.sound_speed = std::sqrt(sc.B * sc.gamma / sc.rho0);
  } else {
    if (c0) {
      sc.sound_speed = *c0;
    } else {
      // Weakly compressible: c0 = 10 * the fastest free-fall speed keeps density
      // fluctuations near 1% (Monaghan 1994).
      double g = std::sqrt(sc.gravity[0] * sc.gravity[0] + sc.gravity[1] * sc.gravity[1] +
                           sc.gravity[2] * sc.gravity[2]);
      sc.sound_speed = std::max(1.0, 10.0 * std::sqrt(2.0 * g * sc.fluid_height()));
    }
    sc.B = sc.rho0 * sc.sound_speed * sc.sound_speed / sc.gamma;
  }
}

void read_fluids(const Params& root, SceneConfig& sc, std::vector<Params>& tables) {
  tables = root.table_array("fluid");
  for (size_t k = 0; k < tables.size(); ++k) {
    const Params& p = tables[k];
    FluidBlock f;
    f.name = p.get_string("name", "fluid" + std::to_string(k));
    f.min = vec3_required(p, "min");
    f.max = vec3_required(p, "max");
    f.velocity = vec3(p, "velocity", {0.0, 0.0, 0.0});
    std::string what = "fluid block '" + f.name + "'";
    check_max_above_min(p, f.min, f.max, what);
    check_inside_domain(p, sc, f.min, f.max, what, "min", "max");
    sc.fluids.push_back(f);
  }
}

void read_obstacles(const Params& root, SceneConfig& sc, std::vector<Params>& tables) {
  tables = root.table_array("obstacle");
  if (tables.size() > size_t(kMaxObstacles))
    tables[kMaxObstacles].fail("", "the scene has " + std::to_string(tables.size()) + " [[obstacle]] entries; at most " +
                                       std::to_string(kMaxObstacles) + " are supported (join boxes that touch, or drop some)");
  const int up = sc.up_axis;
  for (size_t k = 0; k < tables.size(); ++k) {
    const Params& p = tables[k];
    Obstacle o;
    o.name = p.get_string("name");
    if (o.name.empty()) p.fail("name", "must not be empty");
    if (o.name.find(',') != std::string::npos)
      p.fail("name", "'" + o.name + "' contains a comma; obstacle names are listed comma-separated in the output's "
                     "static.h5, so choose a name without one");
    for (size_t j = 0; j < k; ++j)
      if (sc.obstacles[j].name == o.name)
        p.fail("name", "obstacle name '" + o.name + "' is already used by " + tables[j].path() + " (" +
                           tables[j].loc().str() + ")");
    std::string type = p.get_enum("type", {"box", "cylinder"}, "box");
    std::string what = "obstacle '" + o.name + "'";
    if (type == "box") {
      o.type = Obstacle::Type::Box;
      o.min = vec3_required(p, "min");
      o.max = vec3_required(p, "max");
      check_max_above_min(p, o.min, o.max, what);
      check_inside_domain(p, sc, o.min, o.max, what, "min", "max");
    } else {
      o.type = Obstacle::Type::Cylinder;
      o.base = vec3_required(p, "base");
      o.radius = p.get_double_in("radius", std::nullopt, 0.0, kInf, true);
      o.height = p.get_double_in("height", std::nullopt, 0.0, kInf, true);
      // The axis runs along +up_axis from the base, whatever the sign of gravity.
      for (int a = 0; a < 3; ++a) {
        if (a == up) {
          o.min[a] = o.base[a];
          o.max[a] = o.base[a] + o.height;
        } else {
          o.min[a] = o.base[a] - o.radius;
          o.max[a] = o.base[a] + o.radius;
        }
      }
      // Name the key a user would change: the top is "height", a side is "radius"
      // unless the axis itself is already outside.
      for (int a = 0; a < 3; ++a) {
        bool lo_out = o.min[a] < sc.domain_min[a] - kGeomTol, hi_out = o.max[a] > sc.domain_max[a] + kGeomTol;
        if (!lo_out && !hi_out) continue;
        std::string key = "base";
        if (a == up && hi_out && o.base[a] <= sc.domain_max[a]) key = "height";
        if (a != up && o.base[a] >= sc.domain_min[a] && o.base[a] <= sc.domain_max[a]) key = "radius";
        p.fail(key, what + " (bounding box " + vec_str(o.min) + " .. " + vec_str(o.max) +
                        ") reaches outside the domain " + vec_str(sc.domain_min) + " .. " +
                        vec_str(sc.domain_max) + " along " + kAxis[a]);
      }
    }
    sc.obstacles.push_back(o);
  }
}

// Fluid particles of the scene's blocks at its spacing (the lattice initial_state fills).
double fluid_lattice_count(const SceneConfig& sc) {
  double count = 0.0;
  for (const auto& f : sc.fluids) {
    double n = 1.0;
    for (int a = 0; a < 3; ++a) n *= std::floor((f.max[a] - f.min[a]) / sc.spacing + 1e-6);
    count += n;
  }
  return count;
}

void read_resolution(const Params& root, SceneConfig& sc) {
  Params r = section(root, "resolution");
  bool has_spacing = r.has("spacing"), has_count = r.has("target_count");
  if (has_spacing && has_count)
    r.fail("target_count", "give either resolution.spacing or resolution.target_count, not both");
  if (!has_spacing && !has_count) {
    r.get_double("spacing", 0.0);  // register both names for finish()'s suggestions
    r.get_int("target_count", 0);
    throw ConfigError(r.loc().str() + ": key '" + r.key_path("spacing") +
                      "' is required (the particle spacing in metres; or give resolution.target_count)");
  }
  std::string res_key = has_spacing ? "spacing" : "target_count";
  if (has_spacing) {
    sc.spacing = r.get_double_in("spacing", std::nullopt, 0.0, kInf, true);
    r.get_int("target_count", 0);
  } else {
    r.get_double("spacing", 0.0);
    sc.target_count = r.get_int_in("target_count", std::nullopt, 1, std::numeric_limits<int64_t>::max());
    if (sc.fluids.empty())
      r.fail("target_count", "needs at least one [[fluid]] block to derive the spacing from");
    double volume = 0.0;
    for (const auto& f : sc.fluids)
      volume += (f.max[0] - f.min[0]) * (f.max[1] - f.min[1]) * (f.max[2] - f.min[2]);
    sc.spacing = std::cbrt(volume / static_cast<double>(sc.target_count));
  }
  sc.h_ratio = r.get_double_in("h_ratio", 2.0, 1.2, 4.0, true, false);
  sc.boundary_spacing_ratio = r.get_double_in("boundary_spacing_ratio", 1.0, 0.0, 1.0, true, false);

  double smallest = kInf;
  for (int a = 0; a < 3; ++a) smallest = std::min(smallest, sc.domain_max[a] - sc.domain_min[a]);
  if (!(sc.spacing < smallest))
    r.fail(res_key, std::string(res_key == "spacing" ? "spacing " : "the spacing this target_count gives, ") +
                        num(sc.spacing) + " m, is not smaller than the smallest domain extent " + num(smallest) +
                        " m; " + (res_key == "spacing" ? "lower resolution.spacing" : "raise resolution.target_count") +
                        " or enlarge [domain]");
}

void check_fluid_geometry(const Params& root, SceneConfig& sc, const std::vector<Params>& fluid_tables,
                          const std::vector<Params>& obstacle_tables) {
  for (size_t i = 0; i < sc.fluids.size(); ++i)
    for (size_t j = 0; j < sc.obstacles.size(); ++j)
      if (overlaps(sc.fluids[i], sc.obstacles[j], sc.up_axis))
        fluid_tables[i].fail("", "fluid block '" + sc.fluids[i].name + "' overlaps obstacle '" +
                                     sc.obstacles[j].name + "' (" + obstacle_tables[j].path() + " at " +
                                     obstacle_tables[j].loc().str() +
                                     "); shrink the block or move the obstacle");

  Params r = section(root, "resolution");
  std::string res_key = sc.target_count > 0 ? "target_count" : "spacing";
  if (sc.fluids.empty())
    throw ConfigError(root.file() + ": the scene has no [[fluid]] block (give at least one with min and max)");
  const double count = fluid_lattice_count(sc);
  if (count < 1.0)
    r.fail(res_key, "fluid blocks hold no particle at spacing " + num(sc.spacing) +
                        " m; lower resolution.spacing or enlarge the blocks");
  if (count > kMaxParticles)
    r.fail(res_key, "about " + num3(count) + " fluid particles at spacing " + num(sc.spacing) +
                        " m exceed the limit of " + max_particles_text() + "; raise resolution.spacing");
}

void read_adaptivity(const Params& root, SceneConfig& sc) {
  Params p = section(root, "adaptivity");
  AdaptivityConfig& a = sc.adaptivity;
  a.enabled = p.get_bool("enabled", false);
  a.delta_lambda = p.get_double_in("delta_lambda", 0.02, 0.0, 1.0, true, false);
  a.split_offset = p.get_double_in("split_offset", 0.25, 0.0, 0.5, true, true);
  a.split_wall_margin = p.get_double_in("split_wall_margin", 0.25, 0.0, 1.0, false, false);
  // split_clearance: a parent splits only where its children land at least this far
  // (fraction of dx_L) from every other level-0 particle (SplitFlagPass); 0 is off.
  a.split_clearance = p.get_double_in("split_clearance", 0.0, 0.0, 1.0, false, false);
  a.merge = p.get_bool("merge", true);
  a.multi_rate = p.get_bool("multi_rate", false);
  if (a.multi_rate && !a.enabled)
    p.fail("multi_rate", "gives level-0 particles a step of 2 dt, which needs two scales: set adaptivity.enabled = "
                         "true, or drop multi_rate");
  a.hysteresis_steps = p.get_int_in("hysteresis_steps", 0, 0, std::numeric_limits<int32_t>::max());  // an int on the device
  a.capacity_factor = p.get_double_in("capacity_factor", 4.0, 1.0, 64.0);
  const std::string overflow = capacity_overflow(fluid_lattice_count(sc), sc);
  if (!overflow.empty()) p.fail("capacity_factor", overflow);
  a.decide_interval = p.get_int_in("decide_interval", 1, 1, std::numeric_limits<int64_t>::max());
}

void read_time(const Params& root, SceneConfig& sc) {
  Params t = section(root, "time");
  sc.cfl_number = t.get_double_in("cfl_number", 0.4, 0.0, 1.0, true, false);
  sc.end_time = t.get_double_in("end", 1.0, 0.0, kInf, true);
  sc.frame_rate = t.get_double_in("frame_rate", 30.0, 0.0, kInf, true);
  sc.velocity_limit_alpha = t.get_double_in("velocity_limit_alpha", 0.0, 0.0, 1.0);
  // In a two-scale scene the blending scheme owns the Eq. 10 limit (it sets the alpha of
  // every step): a value here would be ignored, so it is refused instead.
  if (sc.adaptivity.enabled && t.has("velocity_limit_alpha"))
    t.fail("velocity_limit_alpha",
           "is for single-scale scenes only; with adaptivity.enabled = true the blending scheme sets the Eq. 10 "
           "limit: set strategies.blending.alpha instead (cfl_simplified; 0.5 by default)");

  const double bound = sc.cfl_number * sc.h_min() / sc.sound_speed;
  const ParamNode* dt = child(t, "dt");
  bool is_number = dt && (std::holds_alternative<double>(dt->value) || std::holds_alternative<int64_t>(dt->value));
  if (!dt || std::holds_alternative<std::string>(dt->value)) {
    std::string s = t.get_string("dt", "auto");
    if (s != "auto") t.fail("dt", "'" + s + "' is neither a step in seconds nor \"auto\"");
    sc.dt = bound;
  } else if (is_number) {
    sc.dt = t.get_double_in("dt", std::nullopt, 0.0, kInf, true);
    if (sc.dt > bound * (1.0 + 1e-9)) {
      // Print enough digits that the two numbers visibly differ.
      int digits = 3;
      auto fmt = [&](double v) {
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
        return std::string(buf);
      };
      while (digits < 17 && fmt(sc.dt) == fmt(bound)) ++digits;
      t.fail("dt", "dt = " + fmt(sc.dt) + " s exceeds the acoustic CFL bound cfl_number*h_min/c0 = " +
                       num3(sc.cfl_number) + "*" + num3(sc.h_min()) + "/" + num3(sc.sound_speed) + " = " +
                       fmt(bound) + " s; lower time.dt, raise time.cfl_number, or lower physics.sound_speed");
    }
  } else {
    t.fail("dt", std::string("expected a step in seconds or \"auto\", got ") + dt->type_name());
  }
  if (sc.end_time < sc.dt)
    t.fail("end", "end = " + num(sc.end_time) + " s is shorter than one step dt = " + num(sc.dt) +
                      " s; raise time.end (or --end) to at least dt, or lower time.dt");
}

void check_camera_pair(const Params& p, const Vec3d& eye, const Vec3d& target) {
  if (eye == target)
    p.fail("target", "camera target " + vec_str(target) +
                         " coincides with the eye: move target (or eye) to the point the camera looks at");
}

void read_camera(const Params& root, SceneConfig& sc) {
  Params c = section(root, "camera");
  CameraConfig& cam = sc.camera;
  cam.eye = vec3(c, "eye", cam.eye);
  cam.target = vec3(c, "target", cam.target);
  check_camera_pair(c, cam.eye, cam.target);
  // Default "up" follows gravity so that a z-up scene is not rendered on its side.
  Vec3d default_up{0.0, 0.0, 0.0};
  default_up[sc.up_axis] = 1.0;
  cam.up = vec3(c, "up", default_up);
  Vec3d dir{cam.target[0] - cam.eye[0], cam.target[1] - cam.eye[1], cam.target[2] - cam.eye[2]};
  Vec3d cr{dir[1] * cam.up[2] - dir[2] * cam.up[1], dir[2] * cam.up[0] - dir[0] * cam.up[2],
           dir[0] * cam.up[1] - dir[1] * cam.up[0]};
  double n_dir = std::hypot(dir[0], dir[1], dir[2]), n_up = std::hypot(cam.up[0], cam.up[1], cam.up[2]);
  if (!(std::hypot(cr[0], cr[1], cr[2]) > 1e-9 * n_dir * n_up))
    c.fail("up", "camera up " + vec_str(cam.up) + " is zero or parallel to the viewing direction");
  cam.fov_y_deg = c.get_double_in("fov", 45.0, 1.0, 179.0, true, true);
  cam.width = static_cast<int>(c.get_int_in("width", cam.width, 16, 8192));
  cam.height = static_cast<int>(c.get_int_in("height", cam.height, 16, 8192));

  auto keys = c.table_array("key");
  for (size_t i = 0; i < keys.size(); ++i) {
    const Params& k = keys[i];
    CameraKey key;
    key.time = k.get_double_in("time", std::nullopt, 0.0, kInf);
    if (i > 0 && !(key.time > cam.keys.back().time))
      k.fail("time", "camera keys must have increasing times, but " + num(key.time) + " follows " +
                         num(cam.keys.back().time));
    key.eye = vec3_required(k, "eye");
    key.target = vec3_required(k, "target");
    check_camera_pair(k, key.eye, key.target);
    cam.keys.push_back(key);
  }
}

void read_probes(const Params& root, SceneConfig& sc) {
  auto tables = root.table_array("probe");
  for (size_t k = 0; k < tables.size(); ++k) {
    const Params& p = tables[k];
    ProbeConfig pr;
    pr.name = p.get_string("name");
    if (!valid_identifier(pr.name))
      p.fail("name", "'" + pr.name + "' is not a valid probe name (letters, digits and _, not starting with a digit)");
    for (size_t j = 0; j < k; ++j)
      if (sc.probes[j].name == pr.name)
        p.fail("name", "probe name '" + pr.name + "' is already used by " + tables[j].path() + " (" +
                           tables[j].loc().str() + ")");
    // Only the keys of the chosen type are read, so finish() rejects the others.
    std::string type = p.get_enum("type", {"front", "height", "pressure", "force"}, "front");
    if (type == "front") {
      pr.type = ProbeType::Front;
      pr.axis = static_cast<int>(std::string(kAxis).find(p.get_enum("axis", {"x", "y", "z"}, "x")[0]));
      int64_t dir = p.get_int("direction", 1);
      if (dir != 1 && dir != -1) p.fail("direction", "must be 1 or -1, got " + std::to_string(dir));
      pr.direction = static_cast<int>(dir);
      pr.spray_min_neighbors = p.get_double_in("spray_min_neighbors", 4.0, 0.0, kInf);
    } else if (type == "height" || type == "pressure") {
      pr.type = type == "height" ? ProbeType::Height : ProbeType::Pressure;
      pr.point = vec3_required(p, "point");
      for (int a = 0; a < 3; ++a)
        if (pr.point[a] < sc.domain_min[a] - kGeomTol || pr.point[a] > sc.domain_max[a] + kGeomTol)
          p.fail("point", "probe point " + vec_str(pr.point) + " lies outside the domain " +
                              vec_str(sc.domain_min) + " .. " + vec_str(sc.domain_max));
    } else {
      pr.type = ProbeType::Force;
      pr.obstacle = p.get_string("obstacle");
      std::vector<std::string> names;
      for (const auto& o : sc.obstacles) names.push_back(o.name);
      if (std::find(names.begin(), names.end(), pr.obstacle) == names.end()) {
        std::string msg = "no obstacle is named '" + pr.obstacle + "'";
        std::string near = closest_name(pr.obstacle, names);
        if (!near.empty()) msg += " (did you mean '" + near + "'?)";
        else if (names.empty()) msg += " (the scene has no [[obstacle]])";
        p.fail("obstacle", msg);
      }
    }
    sc.probes.push_back(pr);
  }
}

void read_output(const Params& root, SceneConfig& sc) {
  Params o = section(root, "output");
  sc.write_frames = o.get_bool("write_frames", true);
  sc.background_writes = o.get_bool("background_writes", true);
  sc.frame_every = o.get_int_in("frame_every", 1, 1, std::numeric_limits<int64_t>::max());
}

void read_plugins(const Params& root, SceneConfig& sc) {
  Params p = section(root, "plugins");
  sc.plugins = p.get_string_list("load", std::vector<std::string>{});
  for (const auto& e : sc.plugins)
    if (e.empty()) p.fail("load", "an entry is empty; give a plugin file (path) or name");
}

void read_guards(const Params& root, SceneConfig& sc) {
  Params p = section(root, "guards");
  GuardConfig& g = sc.guards;
  g.enabled = p.get_bool("enabled", true);
  g.finite = p.get_bool("finite", true);
  g.density_min = p.get_double_in("density_min", 0.0, 0.0, 1.0, false, true);
  // Two scales: a fine particle that comes within a fine spacing of a coarse one gets
  // a transient density spike from the averaged kernel (Eq. 6) of the coarse mass,
  // measured up to rho/rho0 = 2.5 in the paper's split runs that recover from it
  // (docs/physics.md), so the default bound is 3 there and 2 for one scale.
  g.density_max = p.get_double_in("density_max", sc.adaptivity.enabled ? 3.0 : 2.0, 0.0, kInf);
  if (g.density_max != 0.0 && g.density_max <= 1.0)
    p.fail("density_max", "must be above 1 (a ratio rho/rho0; 0 turns the bound off), got " + num(g.density_max));
  // Default: the speed at which a particle crosses the smallest support radius in one
  // step, beyond which the neighbour search (and the CFL reasoning) no longer holds.
  g.speed_limit = p.get_double_in("speed_limit", sc.h_min() / sc.dt, 0.0, kInf);
  g.domain = p.get_bool("domain", true);
  g.domain_margin = p.get_double_in("domain_margin", sc.h(), 0.0, kInf);
  g.open_top_height = p.get_double_in("open_top_height", sc.domain_max[sc.up_axis] - sc.domain_min[sc.up_axis], 0.0, kInf);
  g.check_every = p.get_int_in("check_every", 1, 1, 1000000);
}

void read_checkpoint(const Params& root, SceneConfig& sc) {
  Params p = section(root, "checkpoint");
  sc.checkpoint.every_frames = p.get_int_in("every_frames", 10, 0, std::numeric_limits<int32_t>::max());
  sc.checkpoint.keep = p.get_int_in("keep", 2, 1, 1000);
}

SceneConfig load_from_node(std::shared_ptr<ParamNode> node, const std::string& file,
                           const std::vector<std::string>& overrides) {
  for (const auto& o : overrides) apply_override(*node, o);
  return scene_from_params(Params(std::move(node), "", file));
}

}  // namespace

std::string max_particles_text() { return std::to_string(std::llround(kMaxParticles / 1e6)) + " million"; }

std::string capacity_overflow(double particles, const SceneConfig& sc) {
  const AdaptivityConfig& a = sc.adaptivity;
  if (!a.enabled || std::ceil(a.capacity_factor * particles) <= double(std::numeric_limits<int32_t>::max()))
    return {};
  return "about " + num3(particles) + " fluid particles times " + num(a.capacity_factor) +
         " exceed the 2147483647 particles that 32-bit indices reach; lower adaptivity.capacity_factor or " +
         (sc.target_count > 0 ? "resolution.target_count" : "raise resolution.spacing");
}

double SceneConfig::fluid_height() const {
  double top = 0.0;
  for (const auto& f : fluids) top = std::max(top, f.max[up_axis] - domain_min[up_axis]);
  return top;
}

SceneConfig scene_from_params(const Params& root) {
  SceneConfig sc;
  sc.file = root.file();
  sc.root = root;
  sc.name = section(root, "scene").get_string("name", file_stem(root.file()));
  if (sc.name.empty()) root.table("scene").fail("name", "must not be empty");

  read_domain(root, sc);
  Params physics = section(root, "physics");
  read_physics(physics, sc);
  std::vector<Params> fluid_tables, obstacle_tables;
  read_fluids(root, sc, fluid_tables);
  read_obstacles(root, sc, obstacle_tables);
  read_resolution(root, sc);
  check_fluid_geometry(root, sc, fluid_tables, obstacle_tables);
  derive_sound_speed(physics, sc);
  read_adaptivity(root, sc);
  read_time(root, sc);
  read_camera(root, sc);
  read_performance(root, sc);
  read_probes(root, sc);
  read_output(root, sc);
  read_plugins(root, sc);
  read_guards(root, sc);
  read_checkpoint(root, sc);
  return sc;
}

std::string SceneConfig::row_bits_conflict() const {
  if (adaptivity.enabled)
    return "\"row_bits\" serves single-scale scenes (one grid), but adaptivity.enabled is true; use \"auto\", 0 "
           "or a number of slots";
  if (cells_per_h != 2)
    return "\"row_bits\" needs search cells of h / 2 (its 5 x 5 rows of 8 candidates), but cells_per_h is " +
           std::to_string(cells_per_h) + "; set performance.cells_per_h = 2, or another neighbor_list";
  if (lanes_per_particle > 1)
    return "\"row_bits\" serves one lane per particle, but lanes_per_particle is " +
           std::to_string(lanes_per_particle) + "; set lanes_per_particle = 1 or \"auto\", or another neighbor_list";
  if (staged_search)
    return "\"row_bits\" and staged_search = true exclude each other (the staged density pass walks shared "
           "memory); set one of them off";
  return "";
}

SceneConfig load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::string text = read_text_file(path, "scene file");
  return load_from_node(parse_toml(text, path), path, overrides);
}

SceneConfig load_scene_from_string(const std::string& toml_text, const std::string& name,
                                   const std::vector<std::string>& overrides) {
  return load_from_node(parse_toml(toml_text, name), name, overrides);
}

}  // namespace sph
