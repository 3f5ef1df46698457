// The scene: a plain description of one simulation, filled from a TOML file by
// scene.cpp (strict: types, ranges, geometry, CFL bound). No toml++ here (nvcc-safe).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/config/params.h"

namespace sph {

using Vec3d = std::array<double, 3>;

struct FluidBlock {
  std::string name;
  Vec3d min{}, max{};
  Vec3d velocity{};  // initial velocity (m/s)
};

// The most fluid particles a scene may hold, and the most wall particles its tank may
// need (per particle level): 1,000 million, beyond what one GPU holds (about 175 B per
// particle: 449 million took 74.6 GB on an H100, bench/RESULTS.md, 24th session). Particle
// indices are 32-bit ints on both backends: a two-scale scene's capacity (capacity_factor
// times its particles) is checked against 2^31 - 1 when the scene is loaded, and the loops
// and split/merge slots that can pass 2^31 on the way (3 i of a coordinate, a live count
// plus eight per split request) are 64-bit.
constexpr double kMaxParticles = 1000e6;
// "1000 million", for the messages that name the limit.
std::string max_particles_text();

// The most [[obstacle]] entries a scene may have (the solver's solid list is fixed-size;
// kMaxSolids in core/physics/sph_passes.h is the same number).
constexpr int kMaxObstacles = 8;

struct Obstacle {
  enum class Type { Box, Cylinder };
  std::string name;
  Type type = Type::Box;
  Vec3d min{}, max{};    // Box: corners. Cylinder: bounding box (derived).
  Vec3d base{};          // Cylinder: centre of the bottom disc (vertical axis = up axis)
  double radius = 0.0;   // Cylinder
  double height = 0.0;   // Cylinder
};

enum class ProbeType { Front, Height, Pressure, Force };

struct ProbeConfig {
  std::string name;
  ProbeType type = ProbeType::Front;
  int axis = 0;           // Front: 0/1/2 for x/y/z
  int direction = +1;     // Front: +1 leading edge towards +axis, -1 towards -axis
  double spray_min_neighbors = 0;  // Front: particles with fewer fluid neighbours are spray
  Vec3d point{};          // Height: a point on the vertical line; Pressure: sample point
  std::string obstacle;   // Force: obstacle name
};

struct CameraKey {
  double time = 0.0;
  Vec3d eye{}, target{};
};

struct CameraConfig {
  Vec3d eye{2.0, 1.5, 3.0};
  Vec3d target{0.8, 0.3, 0.3};
  Vec3d up{0.0, 1.0, 0.0};
  double fov_y_deg = 45.0;
  int width = 1280, height = 720;
  std::vector<CameraKey> keys;  // optional keyframes (linear interpolation in time)
};

struct AdaptivityConfig {
  bool enabled = false;          // two scales: low (level 0, base spacing) and high (level 1)
  double delta_lambda = 0.02;    // Eq. 7 blend increment per step
  double split_offset = 0.25;    // child offset per axis, as a fraction of the low spacing dx_L
  double split_wall_margin = 0.25;  // least distance of a new child from walls and obstacles (fraction of dx_L)
  double split_clearance = 0.0;  // least distance of a new child from another level-0 particle (fraction of dx_L; 0: off)
  bool merge = true;             // merging of 8 high-resolution particles
  // Two time steps (issue 8): level-0 particles in state default advance by 2 dt every
  // second step (kick 2 dt, then a drift of dt on each of the two steps), the rest by dt
  // every step; on the second step only the latter are summed (docs/physics.md,
  // "Multi-rate time stepping"). Beyond the paper, which steps every particle with dt.
  bool multi_rate = false;
  int64_t hysteresis_steps = 0;  // minimum steps between a split and a merge of the result
  double capacity_factor = 4.0;  // particle capacity = factor * initial count (>= 1)
  int64_t decide_interval = 1;   // run detector/criterion every k steps
};

// [guards] (issue 9): stop a run that blew up, naming the first offending particle.
struct GuardConfig {
  bool enabled = true;
  bool finite = true;           // NaN or infinite position, velocity or density
  double density_min = 0.0;     // lower bound of rho/rho0 (0: off; spray has low density)
  double density_max = 2.0;     // upper bound of rho/rho0 (0: off)
  double speed_limit = 0.0;     // m/s (resolved at load: default h_min / dt; 0: off)
  double domain_margin = 0.0;   // m the guard box extends beyond [domain] (resolved: default h)
  double open_top_height = 0.0; // m the guard box extends above an open top (default: the domain height)
  bool domain = true;           // particles leaving the domain (open top: + the domain height)
  int64_t check_every = 1;      // steps between guard passes (a trip stops within this many)
};

// [checkpoint] (issue 9): full state every N output frames, for run --resume.
struct CheckpointConfig {
  int64_t every_frames = 10;  // 0: no periodic checkpoint (Ctrl-C still writes one)
  int64_t keep = 2;           // newest checkpoints kept in OUT/checkpoints
};

struct SceneConfig {
  std::string file;  // path of the scene file (for messages)
  std::string name;

  // Tank: solid walls (boundary particles) on every face, the top one optional.
  Vec3d domain_min{}, domain_max{};
  bool open_top = true;
  int up_axis = 1;  // index of the vertical axis (gravity's dominant component)

  // Resolution: fluid particle spacing dx (m) and support radius h = h_ratio * dx.
  double spacing = 0.0;
  int64_t target_count = 0;  // if > 0 in the file, spacing was derived from it
  double h_ratio = 2.0;
  double boundary_spacing_ratio = 1.0;  // boundary sampling of level l: dx_b = ratio * dx_l

  std::vector<FluidBlock> fluids;
  std::vector<Obstacle> obstacles;

  // Physics (SI). Tait (Eq. 5): p = B((rho/rho0)^gamma - 1), B = rho0 c0^2 / gamma.
  double rho0 = 1000.0;
  double gamma = 7.0;
  double B = 0.0;            // derived from sound_speed unless given
  double sound_speed = 0.0;  // c0 (m/s)
  double viscosity = 5.0e-3; // mu (Pa s), Eq. 3
  double artificial_viscosity = 0.0;  // optional Monaghan alpha (0 = off)
  int density_kernel = 0;    // DensityKernel: 0 "spiky" (default), 1 "poly6", 2 "cubic_spline"; | kMixedLargerSupport
  bool gradient_correction = true;  // scalar kernel-gradient normalisation of pressure forces
  // [performance]: GPU threads sharing one particle's candidates (1, 2, 4, 8, 16, 32), or
  // 0 for "auto" (the default): more lanes while the particles alone do not fill the GPU
  // (WorldImpl::lanes(); bench/RESULTS.md has the timings). The CPU backend emulates it.
  int lanes_per_particle = 0;
  // [performance] cells_per_h: level-0 search cells of h_L / cells_per_h (1-3). 2 (the
  // default since the 33rd session, on both backends, so that checkpoints and parity runs
  // share one grid): with whole rows per lane (lane_split) cells of h_L / 2 beat cells of
  // h_L on every scene timed (H100: split_merge 0.2864 -> 0.2633 ms/step, low_res 0.1550
  // -> 0.1312; bench/RESULTS.md, 33rd session); high_res has had 2 since the 19th session.
  int cells_per_h = 2;
  // [performance] heavy_lanes: in adaptive worlds, threads per particle (1-32, a power of
  // two) for the particles whose search widens next to fine ones (CrossingTest), in
  // launches of their own; 0 (the default; 8 lost on an H200, bench/RESULTS.md): one launch for all.
  int heavy_lanes = 0;
  // [performance] substep_lanes (adaptivity.multi_rate): threads per particle (1-32, a power
  // of two) of the second steps' passes over the fast particles; 0 "auto": 32 on the CUDA
  // backend, lanes_per_particle on the CPU.
  int substep_lanes = 0;
  bool fuse_integrate = true;  // integrate in the forces pass where nothing runs between ([performance])
  // [performance] sort: 0 "radix" (CUB's radix sort of the cell keys), 1 "counting" (each
  // particle to its cell's offset plus its atomic rank, then ordered by index within the
  // cell: the same order, two launches instead of the radix passes), or -1 "auto" (the
  // default): counting on the CUDA backend, where it halves keys+sort (bench/RESULTS.md,
  // 21st session), radix on the CPU backend. World resolves "auto" (resolved_for()).
  signed char counting_sort = -1;
  // [performance] cuda_graphs: replay steps from CUDA graphs on the CUDA backend (emulated
  // on the CPU backend, the same results without a speed-up): 1 on, 0 off, -1 "auto" (the
  // default): on for the CUDA backend, off on the CPU backend (docs/ARCHITECTURE.md).
  // bool-sized like the bools they were, so SceneConfig's layout is unchanged.
  signed char cuda_graphs = -1;
  // [performance] neighbor_list: slots per particle for the neighbours the density pass
  // found, which the force pass then reads instead of searching again (0 = off). A
  // particle's T lanes get slots / T each; a lane with more neighbours than fit searches
  // again. -1 = "auto" (the default): kAutoNeighborListCpu slots on the CPU backend,
  // where the list is measured faster; on the CUDA backend the row bits where they apply
  // (auto_row_bits), else a list for worlds of several lanes per particle
  // (auto_list_slots_cuda), else off (World resolves it; neighbor_list_slots()). kNeighborRowBits (-2) = "row_bits": one
  // bit per candidate of the search's rows instead of slots (single-scale worlds).
  int neighbor_list = -1;
  // [performance] staged_search: the density pass of a single-scale world searches a
  // shared-memory copy of the cells around each block of 256 particles
  // (core/neighbors/staged.h; one thread per particle). The same sums bit for bit, but
  // slower on the H200 (bench/RESULTS.md, 26th session), so off by default.
  // staged_capacity: candidates a block's copy holds (a block whose cells hold more
  // searches global memory): 20 bytes of shared memory each, and 2 per cell for 1.5 cells
  // each (3072: 70 KB per block, three blocks per SM).
  bool staged_search = false;
  // [performance] boundary_skip: the density and force passes skip the walk of the wall
  // grid for particles whose cell has no boundary particle within reach (one byte per
  // wall cell; the same sums bit for bit). On by default; false walks it everywhere.
  bool boundary_skip = true;
  // [performance] boundary_cells_per_h: the wall grids' cells are h_l / this (1 or 2).
  int boundary_cells_per_h = 1;
  // [performance] team_order: which particle the density and force passes hand to the
  // first thread group: 0 "forward" (particle 0 first), 1 "last_first" (the last one
  // first), -1 "auto" (the default): last_first in adaptive worlds, whose sorted order
  // ends with the level-1 particles and their wide searches, forward otherwise
  // (WorldImpl::team_last_first). The same results bit for bit either way.
  signed char team_order = -1;
  // [performance] team_groups: the order in which the density and force passes take the
  // particles (WorldImpl::group_order). 0 "none": the sorted order (or team_order's
  // reverse). 1 "walls": first those whose cell has a wall particle within reach
  // (boundary_skip's flags), then the others; 2 "neighbors": first those that had at
  // least group_min_neighbors neighbours in the last density pass. Each group keeps the
  // sorted order, and a warp then holds particles with like searches; team_order no
  // longer applies. The same results bit for bit. -1 "auto" (the default): "walls" for
  // single-scale scenes of at least kAutoTeamGroupsMin particles on the CUDA backend,
  // "none" otherwise (auto_team_groups; the world holds the resolved value).
  signed char team_groups = -1;
  // [performance] lane_split: how the lanes of a team (lanes_per_particle > 1) share a
  // particle's candidates (RowSplit, core/neighbors/grid.h): 0 "candidates": every lane
  // takes every T-th candidate of every row; 1 "rows": every lane takes every T-th row of
  // the search box (dealt out before culling), culls it and takes what is left of it
  // whole; -1 "auto" (the default): "rows" on the CUDA backend (with cells of h_L / 2,
  // H100, 33rd session: split_merge 0.2864 -> 0.2633 ms/step, low_res 0.1550 -> 0.1312;
  // bench/RESULTS.md), "candidates" on the CPU backend. The sums change by rounding
  // (another order per lane). bool-sized, as the bool it was.
  signed char lane_split_rows = -1;
  int group_min_neighbors = 24;
  int staged_capacity = 3072;
  double cohesion = 0.0;     // surface tension coefficient (Akinci 2013 cohesion kernel)
  Vec3d gravity{0.0, -9.81, 0.0};

  // Time.
  double dt = 0.0;       // step (s)
  double end_time = 1.0; // s
  double frame_rate = 30.0;  // output frames per simulated second
  double cfl_number = 0.4;   // dt <= cfl_number * h_min / c0 (checked at load)
  double velocity_limit_alpha = 0.0;  // Eq. 10: |v| <= alpha h / dt (0 = off)

  CameraConfig camera;
  std::vector<ProbeConfig> probes;
  AdaptivityConfig adaptivity;

  // [plugins] load: plugin files or names, loaded before the strategies are made
  // (plugins/host/plugin_loader.h, load_plugins_for_scene).
  std::vector<std::string> plugins;

  // Output options.
  bool write_frames = true;
  bool background_writes = true;  // frame and checkpoint files written on a thread of their own
  int64_t frame_every = 1;  // write every k-th output frame to HDF5 (probes/stats every frame)

  GuardConfig guards;
  CheckpointConfig checkpoint;

  // The whole parameter tree: strategies read their own tables ([strategies.*]) from it;
  // root.finish() is called once everything has been read, so unknown keys fail.
  Params root;

  double h() const { return h_ratio * spacing; }  // base (level 0) support radius
  double h_min() const { return adaptivity.enabled ? 0.5 * h() : h(); }
  double fluid_height() const;  // highest fluid top above the tank floor (m)
  // The neighbour-list slots of this scene on a backend before the world's choice of
  // lanes: neighbor_list, or for "auto" 64 on the CPU backend and 0 on the CUDA backend,
  // where the world may still choose a list from its lanes and capacity (the overload
  // below; the slots a world uses are NeighborPack::slots).
  int neighbor_list_slots(bool cuda_backend) const {
    if (neighbor_list == kNeighborRowBits) return 0;
    return neighbor_list >= 0 ? neighbor_list : (cuda_backend ? 0 : kAutoNeighborListCpu);
  }
  // neighbor_list = "row_bits": the row bits instead of slots (single-scale worlds; "auto"
  // may resolve to them too on the CUDA backend, auto_row_bits).
  static constexpr int kNeighborRowBits = -2;
  bool neighbor_row_bits() const { return neighbor_list == kNeighborRowBits; }
  // Why this scene's other settings cannot serve the row bits ("" when they can): the
  // scene loader and the world (for a SceneConfig made in code) both ask, with the key
  // performance.neighbor_list.
  std::string row_bits_conflict() const;
  // This scene with the "auto" performance settings that World resolves when it is made
  // (sort, cuda_graphs, lane_split) set for a backend; neighbor_list stays as given (neighbor_list_slots()).
  SceneConfig resolved_for(bool cuda_backend) const {
    SceneConfig s = *this;
    if (s.counting_sort < 0) s.counting_sort = cuda_backend ? 1 : 0;
    if (s.cuda_graphs < 0) s.cuda_graphs = cuda_backend ? 1 : 0;
    if (s.lane_split_rows < 0) s.lane_split_rows = cuda_backend ? 1 : 0;
    return s;
  }
  // team_groups "auto" for a world on a backend with `particles` fluid particles at the
  // start: "walls" (1) for single-scale scenes of at least kAutoTeamGroupsMin particles
  // on the CUDA backend, else "none" (0). H200, 28th session: high_res (274,625) 7.0 %
  // and the 3.9M-particle column 16.9 % faster with "walls"; low_res (32,768) 0.9 % and
  // the adaptive scenes 3.7-5.6 % slower (the flags, scan and order cost 17-28 us a
  // step). Explicit settings are returned as they are.
  static int auto_team_groups(int setting, bool cuda_backend, bool adaptive, int64_t particles) {
    if (setting >= 0) return setting;
    return cuda_backend && !adaptive && particles >= kAutoTeamGroupsMin ? 1 : 0;
  }
  static constexpr int64_t kAutoTeamGroupsMin = 100000;
  // lanes_per_particle "auto" for `total` particles on a device with `resident_threads`
  // resident threads (0 on the CPU backend: one lane): the most lanes, up to 8, while
  // total * lanes stays within 3/4 of the resident threads, counting two threads per lane
  // (so that the particles alone do not fill the card) except in two-scale worlds whose
  // lanes take whole rows (lane_split "rows"), whose coarse particles next to fine ones
  // walk many short rows of the fine grid that 8 lanes share better (H100, 35th session:
  // split_merge at 38k particles 0.2541 -> 0.2145 ms/step at 8 lanes instead of 4; low_res,
  // single scale, 0.1280 -> 0.1447, so single-scale worlds keep 4; bench/RESULTS.md).
  static int auto_lanes(int64_t total, int64_t resident_threads, bool two_scale_rows) {
    const int64_t budget = resident_threads * 3 / 4;
    const int64_t per = two_scale_rows ? 1 : 2;
    int l = 1;
    while (l < 8 && total * (per * l) <= budget) l *= 2;
    return l;
  }
  // neighbor_list resolved to the row bits: "row_bits", or "auto" on the CUDA backend for
  // a single-scale world with search cells of h / 2 (cells_per_h 2; with other cells
  // the bits rarely fit) and without the staged search that runs one lane per particle
  // anyway (lanes_per_particle 1, or "auto" (0) choosing 1: auto_lanes, the world's
  // choice), where they win (H200: high_res -15 %, 4M -8 %; bench/RESULTS.md, 30th
  // session). Slots given as a number keep the slots.
  static bool auto_row_bits(int neighbor_list, bool cuda_backend, bool adaptive, bool staged, int cells_per_h,
                            int lanes_setting, int auto_lanes) {
    if (neighbor_list == kNeighborRowBits) return true;
    if (neighbor_list != -1 || !cuda_backend || adaptive || staged || cells_per_h != 2) return false;
    return lanes_setting == 1 || (lanes_setting == 0 && auto_lanes == 1);
  }
  // "auto" on the CPU backend: 64 slots (bench/RESULTS.md, ninth session: the force pass
  // 1.8-1.9 times faster on the dam break, split_merge and high_res; 256 B per particle).
  static constexpr int kAutoNeighborListCpu = 64;
  // neighbor_list "auto" on the CUDA backend for a world whose density and force passes
  // run `lanes` threads per particle (the most of lanes_per_particle and heavy_lanes)
  // and do not use the row bits, with room for `capacity` particles: kAutoListPerLane
  // slots per lane where that list takes at most kAutoListMaxBytes, else 24 or 16 per
  // lane where those fit, else off; off with one lane (on an H100 single-scale scenes of
  // about 100k particles and more, two-scale ones of 200k: auto_lanes; there the row bits
  // serve where they apply, and the memory per particle counts). H100, 39th
  // session (bench/RESULTS.md): low_res and dam_break_pillar 0.1113 -> 0.0966 ms/step
  // (4 lanes; 16, 24 and 32 slots per lane alike), split_merge 0.1725 -> 0.1500 and
  // split_only 0.1717 -> 0.1488 (8 lanes; 16 per lane 0.1657, 24 0.1511, 32 0.1500);
  // 8 slots per lane lose (low_res 0.1185 on an H200): lanes that overflow search again.
  static int auto_list_slots_cuda(int lanes, int64_t capacity) {
    if (lanes < 2) return 0;
    for (int per : {kAutoListPerLane, 24, 16}) {
      const int64_t slots = int64_t(per) * lanes;
      if (capacity * slots * int64_t(sizeof(uint32_t)) <= kAutoListMaxBytes) return int(slots);
    }
    return 0;
  }
  static constexpr int kAutoListPerLane = 32;
  static constexpr int64_t kAutoListMaxBytes = int64_t(256) << 20;
  // The slots a world with `lanes` lanes per particle and room for `capacity` particles
  // uses on a backend: neighbor_list_slots(cuda_backend), with "auto" on the CUDA
  // backend resolved by auto_list_slots_cuda (row_bits: whether the world uses the bits,
  // auto_row_bits, which take the place of slots).
  int neighbor_list_slots(bool cuda_backend, bool row_bits, int lanes, int64_t capacity) const {
    if (row_bits) return 0;
    if (neighbor_list == -1 && cuda_backend) return auto_list_slots_cuda(lanes, capacity);
    return neighbor_list_slots(cuda_backend);
  }
};

// Empty where a two-scale scene's particle capacity (adaptivity.capacity_factor times its
// `particles` fluid particles) stays within the 2^31 - 1 that 32-bit particle indices
// reach, else what is wrong and what to change (the caller names the key). Checked when
// the scene is loaded (the lattice count) and again once the fluid is sampled.
std::string capacity_overflow(double particles, const SceneConfig& sc);

// Load and validate. overrides are "--set key.path=value" strings, applied before reading.
// Throws ConfigError ("file:line:col: key 'x.y': what is wrong; what to do").
SceneConfig load_scene(const std::string& path, const std::vector<std::string>& overrides = {});
SceneConfig load_scene_from_string(const std::string& toml_text, const std::string& name,
                                   const std::vector<std::string>& overrides = {});

// Parse the tree into a SceneConfig (used by both loaders). Does not call root.finish().
SceneConfig scene_from_params(const Params& root);

}  // namespace sph
