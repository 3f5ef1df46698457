// WorldImpl<Exec>: the whole step of Algorithm 1 written once over an execution
// backend. Included by world_cpu.cpp (CpuExec) and world_cuda.cu (CudaExec) only.
#pragma once
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numeric>
#include <optional>

#include "core/adaptivity/split_merge.h"
#include "core/algo/sort_scan.h"
#include "core/strategy/registry.h"
#include "core/base/error.h"
#include "core/memory/buffer.h"
#include "core/neighbors/near_flags.h"
#include "core/particles/store.h"
#include "core/physics/sph_passes.h"
#include "core/sim/stats_pass.h"
#include "core/sim/world.h"

namespace sph {

// Force of the fluid on each boundary particle: the reaction of the pressure and
// friction terms of ForcesPass (gather over fluid neighbours, no atomics).
struct BoundaryForcePass {
  ParticleView P;
  GridView grid;       // the fluid grid of this boundary set's level
  BoundaryLevel bnd;   // one level's boundary set
  SphConsts C;
  float h;             // support of this level
  const float* gnorm;  // the gradient normalisation of the last density pass
  Vec3* force;
  SPH_HD void operator()(int b) const {
    Vec3 xb = bnd.pos[b];
    Vec3 f{};
    const float psi = bnd.psi;
    grid.for_each_candidate(xb, h, [&](uint32_t i) {
      Vec3 d = P.pos[i] - xb;
      float r2 = length2(d);
      float hi = P.h[i];
      if (r2 >= hi * hi || r2 <= 0.f) return;
      float r = sqrtf(r2);
      float m = P.blend[i] * P.mass[i];
      float rhoi = P.rho[i];
      f += grad_pressure(d, r, hi, C.density_kernel) * (m * C.rho0 * psi * P.p[i] / (rhoi * rhoi) * gnorm[i]);
      f += P.vel[i] * (m * C.mu / rhoi * psi * lap_visc(r, hi));
    });
    force[b] = f;
  }
};

template <class Exec>
class WorldImpl final : public World {
  // Live bytes of every buffer the world holds (device_bytes()); declared first, so that
  // it outlives them all.
  AllocTally m_tally;

 public:
  // The "auto" performance settings are resolved for this backend here, so scene() and
  // the strategies see what the world does.
  explicit WorldImpl(const SceneConfig& scene) : m_scene(scene.resolved_for(Exec::backend == Backend::Cuda)) {
    ScopedAllocTally scope(m_tally);  // every buffer made here joins the world's tally
    init();
  }
  ~WorldImpl() override { drop_graphs(); }  // recorded steps go before the buffers they use

  Backend backend() const override { return Exec::backend; }
  const SceneConfig& scene() const override { return m_scene; }
  double time() const override { return m_time; }
  int64_t steps() const override { return m_steps; }
  size_t capacity() const override { return m_capacity; }
  size_t device_bytes() const override { return m_tally.bytes; }
  std::vector<std::pair<std::string, size_t>> device_bytes_by_buffer() const override { return m_tally.parts; }
  void set_timing(bool on) override {
    m_timing = on;
    m_times = PhaseTimes{};
  }
  PhaseTimes phase_times() const override { return m_times; }
  GraphCounts graph_counts() const override { return {m_graph_records, m_graph_replays}; }
  StagedCounts staged_counts() const override {
    unsigned long long t[2] = {0, 0};
    Exec::to_host(t, m_staged_tally.data(), sizeof t);
    return {int64_t(t[0]), int64_t(t[1])};
  }
  SubstepSkin substep_skin() const override {
    SubstepSkin k;
    if (!m_multi_rate) return k;
    uint32_t bits[2];
    Exec::to_host(bits, m_skin_dev.data(), sizeof bits);
    for (int l = 0; l < 2; ++l) {
      k.measured[l] = float_of_bits32(bits[l]);
      k.bound[l] = m_skin[l];
    }
    return k;
  }
  CameraState camera() const override { return m_camera ? *m_camera : camera_at(m_scene.camera, m_time); }
  void set_camera(const CameraState& c) override { m_camera = c; }
  void clear_camera() override { m_camera.reset(); }

  void step() override {
    if (m_graph_broken)
      throw DeviceError("this world's state was lost when a CUDA graph of a step failed to record or launch; "
                        "create the world again (performance.cuda_graphs = false runs without graphs)");
    if constexpr (Exec::supports_graphs) {
      if (graphs_usable()) return step_from_graph();
    }
    step_body();
  }

  // One step of Algorithm 1 (below), launched directly, or recorded into / replayed from a
  // CUDA graph by step_from_graph().
  void step_body() {
    const int rate = rate_phase();
    // The second step of a multi-rate pair keeps the first one's sort where it may
    // (substep_keeps_sort): the searches widen by the skin measured in its pack instead
    // (SkinPackPass), and level-0 particles search the level-1 grid wherever they are (the
    // occupancy is the first step's).
    const bool keep = substep_keeps_sort();
    auto t3 = keep ? now() : rebuild();
    ConstsOverride widen(m_consts, keep, m_skin_dev.data());
    // Algorithm 1: density and pressure (Eqs. 4-5, 8), forces (Eqs. 1-3, 6, 8), the
    // resampling criteria (Section 4.3), integration with blending (Eqs. 7, 10), then
    // splitting and merging (Sections 5.1, 5.2).
    ParticleView P = view();
    IntegratePass integ{P, m_acc.data(), m_consts, m_delta_lambda, rate};
    const bool decide = deciding();
    // Nothing runs between the forces and the integration on this step: one fused pass
    // (its time counts as forces; performance.fuse_integrate).
    const bool fused = m_scene.fuse_integrate && !decide && !(m_adaptive && m_blending->has_step_hook());
    // A second step sums only the particles that are not slow (listed after the pack,
    // FastListPass); after a sort, though, every particle needs its packed density again
    // (the packed arrays follow the order).
    const bool fast_only = rate == kRateSecond;
    density(P, fast_only && keep ? &integ : nullptr, fused);
    if (m_adaptive) {
      m_blending->after_density(context());  // no-op for cfl_simplified
      if (m_blending->changes_density())
        Exec::for_each_dev("pack aux", d_live(), m_bound, PackAuxPass{P, m_gnorm.data(), pack()});
    }
    auto t4 = lap(t3, m_times.density);
    if (m_row_bits)
      forces_pass<kListRowBits>(P, integ, fused, fast_only, keep);
    else if (use_list())
      forces_pass<kListSlots>(P, integ, fused, fast_only, keep);
    else
      forces_pass<kListOff>(P, integ, fused, fast_only, keep);
    // The next step (the second of a pair) may keep this sort unless particles were
    // appended (a decision) or the skin is off.
    m_sort_reusable = rate == kRateFirst && !decide && m_skin[0] > 0.f;
    if (fused) {
      lap(t4, m_times.forces);
      finish_step();
      return;
    }
    auto t5 = lap(t4, m_times.forces);
    if (decide) {
      StrategyContext ctx = context();
      if (m_criterion->needs_surface()) m_detector->detect(ctx);
      m_criterion->decide(ctx);
    }
    if (m_adaptive) m_blending->on_step(context());
    auto t5b = lap(t5, m_times.adapt);
    Exec::for_each_dev("integrate", d_live(), m_bound, integ);
    auto t6 = lap(t5b, m_times.integrate);
    if (decide) {
      split();
      if (m_scene.adaptivity.merge) merge();
      // Splitting and merging append particles: learn the new total (one small copy
      // every decide_interval steps), so that sorts and launches cover only
      // [0, total) instead of the whole capacity.
      int total = 0;
      Exec::to_host(&total, d_total(), sizeof(int));
      m_bound = launch_bound(total);
      m_total_hint = total;
    }
    lap(t6, m_times.adapt);
    finish_step();
  }
  // --- multi-rate time stepping (adaptivity.multi_rate; docs/physics.md) ---
  // Steps come in pairs: the first (even step count) sums every particle and gives the
  // slow ones (rate_slow: level 0, state default) a kick of 2 dt; the second sums only the
  // others and drifts the slow ones. Decisions run on first steps only.
  int rate_phase() const {
    if (!m_multi_rate) return kRateSingle;
    return m_steps % 2 == 0 ? kRateFirst : kRateSecond;
  }
  // Split/merge decisions every decide_interval steps; with multi-rate on the first step
  // of the pair that holds the multiple, one step later at most: the same count for
  // intervals of 2 and more, half as many for 1 (every first step).
  bool deciding() const { return deciding_at(m_steps); }
  bool deciding_at(int64_t step) const {
    if (!m_adaptive) return false;
    const int64_t k = m_scene.adaptivity.decide_interval;
    if (!m_multi_rate) return step % k == 0;
    return step % 2 == 0 && (step % k == 0 || (step + 1) % k == 0);
  }
  bool substep_keeps_sort() const { return rate_phase() == kRateSecond && m_sort_reusable; }
  // The skin of a second step that keeps the first step's sort, per grid: no particle of
  // level l moves more than alpha h_l in one step (Eq. 10 caps |v| at alpha h / dt for a
  // particle's own step: dt, or 2 dt for the slow ones, which drift dt of it), and a
  // collision moves it at most as far again (it is projected back to the surface it
  // crossed within that step): 2 alpha h_l. 0 (sort every step) where the level-0 skin
  // exceeds kMaxSkin h_L, or where the "gather" support's pass would need it too.
  static constexpr float kMaxSkin = 0.25f;
  float multi_rate_skin(int l) const {
    if (!m_multi_rate || !(m_consts.vel_alpha > 0.f)) return 0.f;
    if (m_consts.density_kernel & kMixedGather) return 0.f;
    if (2.f * m_consts.vel_alpha > kMaxSkin) return 0.f;
    return 2.f * m_consts.vel_alpha * m_consts.level_h[l];
  }
  // The constants of one step with the skin (restored when the step ends, or throws).
  struct ConstsOverride {
    SphConsts& c;
    SphConsts saved;
    bool on;
    ConstsOverride(SphConsts& cs, bool widen, const uint32_t* skin) : c(cs), saved(cs), on(widen) {
      if (!on) return;
      c.search_skin = skin;
      c.level1_near = nullptr;
    }
    ~ConstsOverride() {
      if (on) c = saved;
    }
    ConstsOverride(const ConstsOverride&) = delete;
    ConstsOverride& operator=(const ConstsOverride&) = delete;
  };
  bool m_multi_rate = false;
  Buffer<int, Exec> m_fast, m_fast_count;  // FastListPass
  bool m_sort_reusable = false;  // the last step was a first step without a decision
  // multi_rate_skin() of each grid: the bound on a step's move. Second steps keep the sort
  // only where it is positive; they widen the searches by the measured moves instead.
  float m_skin[2] = {0.f, 0.f};
  // The measured skin of the next second step that keeps the sort, per grid (float bits;
  // SkinPackPass), and whether restore_state() set it to the bound instead (a checkpoint
  // without the sort's packed positions), so that the next such step packs without
  // measuring (its packed positions are not the sort's).
  Buffer<uint32_t, Exec> m_skin_dev;
  bool m_skin_restored = false;

  void finish_step() {
    Exec::check("step");
    ++m_steps;
    ++m_times.steps;
    m_time = double(m_steps) * m_scene.dt;
  }

  // --- CUDA graphs (performance.cuda_graphs; docs/ARCHITECTURE.md, "CUDA graphs per step") ---
  // A step that makes no split/merge decision launches the same work every time, given
  // which arrays the reorder swaps in (the store's buffer pointers), the launch bound and
  // the lanes per particle. Such a step is recorded once per key as a CUDA graph; later
  // steps with the same key run their host code with launches suppressed (so that the
  // reorder's buffer swaps happen on the host) and launch the graph instead. Steps that
  // decide (they read the new total on the host), timed steps (set_timing) and blending
  // schemes that are not graph_safe() always launch directly.
  bool graphs_usable() const {
    if (!m_scene.cuda_graphs || m_timing) return false;
    if (m_adaptive) {
      if (deciding()) return false;
      if (!m_blending || !m_blending->graph_safe()) return false;
    }
    return true;
  }
  // A key's first step runs directly and leaves an entry without a graph (exec null);
  // its second step records. Running directly first loads every kernel of the step
  // (lazy module loading, the default since CUDA 12.2, loads a kernel at its first
  // launch, and drivers before CUDA 12.3 cannot do that inside a stream capture).
  struct GraphEntry {
    std::vector<const void*> key;
    void* exec = nullptr;
    uint64_t last_use = 0;
  };
  // The reorder's arrays repeat every two steps (ParticleStore::permute), so two graphs
  // serve a launch bound; a few bounds are kept (the least recently used entry goes).
  static constexpr size_t kMaxGraphs = 8;
  void step_from_graph() {
    std::vector<const void*>& key = m_graph_key;
    key.clear();
    m_store.buffer_pointers(key);
    key.push_back(reinterpret_cast<const void*>(uintptr_t(m_bound)));
    key.push_back(reinterpret_cast<const void*>(uintptr_t(lanes())));
    // Multi-rate: the phase, and whether a second step sorts, change what is launched.
    key.push_back(reinterpret_cast<const void*>(uintptr_t(rate_phase() * 2 + (substep_keeps_sort() ? 1 : 0))));
    ++m_graph_clock;
    auto it = std::find_if(m_graphs.begin(), m_graphs.end(), [&](const GraphEntry& e) { return e.key == key; });
    if (it == m_graphs.end()) {
      if (m_graphs.size() >= kMaxGraphs) {
        auto old = std::min_element(m_graphs.begin(), m_graphs.end(),
                                    [](const GraphEntry& a, const GraphEntry& b) { return a.last_use < b.last_use; });
        Exec::graph_destroy(old->exec);
        m_graphs.erase(old);
      }
      m_graphs.push_back(GraphEntry{key, nullptr, m_graph_clock});
      step_body();  // a direct step: host and device stay in step if it throws
      return;
    }
    GraphEntry& e = *it;
    e.last_use = m_graph_clock;
    // The host part of the step (buffer swaps, the step count) runs before the graph is
    // launched: if anything up to the launch throws, the device did not do that step and
    // the world cannot go on (m_graph_broken, set once the host part starts and cleared
    // once the graph is launched).
    if (e.exec) {
      m_graph_broken = true;
      Exec::set_replaying(true);
      try {
        step_body();
      } catch (...) {
        Exec::set_replaying(false);
        throw;
      }
      Exec::set_replaying(false);
      Exec::graph_launch(e.exec);
      ++m_graph_replays;
      m_graph_broken = false;
      return;
    }
    Exec::graph_begin();  // nothing has changed yet if this throws
    m_graph_broken = true;
    try {
      step_body();
    } catch (...) {
      Exec::graph_abort();
      throw;
    }
    e.exec = Exec::graph_end();
    Exec::graph_launch(e.exec);
    ++m_graph_records;
    m_graph_broken = false;
  }
  void drop_graphs() {
    if constexpr (Exec::supports_graphs)
      for (GraphEntry& e : m_graphs) Exec::graph_destroy(e.exec);
    m_graphs.clear();
  }
  // Host bound of the launches over particles after splits and merges changed the total:
  // the total itself, or with CUDA graphs the total rounded up to kGraphBoundQuantum
  // (within the capacity), so that a slowly growing count does not make every decision
  // interval record new graphs. Particles in [total, bound) get the invalid cell key and
  // are left out by every pass (they read the device counts), so results do not change.
  static constexpr int64_t kGraphBoundQuantum = 4096;
  int64_t launch_bound(int total) const {
    int64_t b = std::max<int64_t>(total, 1);
    if (Exec::supports_graphs && m_scene.cuda_graphs) {
      b = (b + kGraphBoundQuantum - 1) / kGraphBoundQuantum * kGraphBoundQuantum;
      b = std::min<int64_t>(b, int64_t(m_capacity));
    }
    return b;
  }

  NeighborPack pack() {
    NeighborPack k;
    k.posh = m_posh.data();
    k.velw = m_velw.data();
    k.aux = m_aux.data();
    if (use_list()) {
      k.list = m_nlist.data();
      k.slots = m_list_slots;
      k.stride = int64_t(m_capacity);
    }
    if (m_row_bits) row_bits_view(k.bits);
    return k;
  }
  // performance.neighbor_list = "row_bits": the words of the reorder's scratch (which
  // swaps with the fields at every reorder, so they are looked up for every pass), or
  // the world's own where the scratch has fewer than seven per particle.
  void row_bits_view(RowBitsView& v) {
    constexpr int W = RowBitsView::kWords;
    if (!m_nbits.data() && m_store.scratch_words(v.base, W) == W) return;
    for (int w = 0; w < W; ++w) v.base[w] = m_nbits.data() + size_t(w) * m_capacity;
  }
  // performance.neighbor_list: the force pass reads the neighbours the density pass
  // listed (each lane its own, NeighborPack).
  bool use_list() const { return m_list_slots > 0; }
  // Threads per particle of the density and force passes: the scene's lanes_per_particle,
  // or for "auto" the most (up to 8) that keep the particles times lanes within 3/4 of
  // the threads the GPU holds at once, so that a small scene still fills the card. On the
  // H100 (bench/RESULTS.md) that picks 1 lane at 275k particles, 4 at 33k-40k: the
  // fastest of 1/2/4/8 there, or within 2% of it (8 lanes at 40k). The CPU backend
  // emulates a team (CpuExec); "auto" is one lane there. With performance.staged_search
  // (single-scale worlds) both passes run one lane: the staged density pass is one thread
  // per particle, and the force pass must read the neighbour list with the same lanes
  // (also where a SceneConfig made in code gives more lanes, which the loader refuses).
  // The row bits run one lane too (more given lanes are refused, row_bits_conflict).
  int lanes() const {
    if (staged_on() || m_row_bits) return 1;
    if (m_lanes > 0) return m_lanes;
    return auto_lanes();
  }
  int auto_lanes() const {
    // From the total, not the launch bound (which CUDA graphs round up): the choice,
    // and with it the order of the neighbour sums, does not depend on graphs being on.
    return SceneConfig::auto_lanes(m_total_hint, Exec::resident_threads(),
                                   m_adaptive && m_scene.lane_split_rows > 0);
  }
  // Packs what neighbours read (positions, supports, velocities, weights), then the
  // density pass (Eqs. 4-5, 6, 8) over the packed arrays.
  // With `fast` (the second step of a multi-rate pair that kept the sort, its integration)
  // the particles that are not slow are listed after the pack (and with `drift` the slow
  // ones drifted, FastListPass), and the density pass sums the listed ones only.
  void density(const ParticleView& P, const IntegratePass* fast = nullptr, bool drift = false) {
    const bool fast_only = fast != nullptr;
    if (fast_only && !m_skin_restored) {  // a second step that keeps the sort: measure the skin
      Exec::fill_bytes(m_skin_dev.data(), 0, 2 * sizeof(uint32_t));
      const SkinPackPass f{PackPass{P, pack()}, m_skin_dev.data(), {m_skin[0], m_skin[1]}};
      Exec::for_each_dev("pack", d_live(), m_bound, f);
    } else {
      Exec::for_each_dev("pack", d_live(), m_bound, PackPass{P, pack()});
    }
    if (fast_only) {
      m_skin_restored = false;
      Exec::fill_bytes(m_fast_count.data(), 0, sizeof(int));
      Exec::for_each_dev("fast list", d_live(), m_bound, FastListPass{*fast, m_fast.data(), m_fast_count.data(), drift});
    }
    if ((m_consts.density_kernel & kMixedGather) && m_consts.num_levels > 1)
      Exec::for_each_dev("gather support", d_live(), m_bound,
                         GatherSupportPass{P.level, pack(), grid_view(0), m_consts.level_h[0], m_consts.level_h[1]});
    if (heavy_lanes() > 0) {  // the particles next to the other scale, for their own launches
      Exec::fill_bytes(m_heavy_count.data(), 0, sizeof(int));
      Exec::for_each_dev("heavy list", d_live(), m_bound,
                         HeavyListPass{m_posh.data(), crossing_test(), m_heavy.data(), m_heavy_count.data()});
    }
    if (staged_on()) {
      if (use_list())
        staged_density_pass<kListSlots>(P);
      else
        staged_density_pass<kListOff>(P);
      return;
    }
    if (m_row_bits)
      density_pass<kListRowBits>(P, fast_only);
    else if (use_list())
      density_pass<kListSlots>(P, fast_only);
    else
      density_pass<kListOff>(P, fast_only);
  }
  // performance.staged_search: single-scale worlds only (the tile's window covers the
  // level-0 grid), one thread per particle.
  bool staged_on() const { return m_scene.staged_search && m_consts.num_levels == 1; }
  template <int kList>
  void staged_density_pass(const ParticleView& P) {
    const int cap = m_scene.staged_capacity;
    const StagedDensityPass<kList> f{
        DensityPassT<kList>{P, {grid_view(0), grid_view(1)}, m_bview, m_consts, m_gnorm.data(), pack()},
        StagedWindow<1, 1>{cap, cap + cap / 2, m_staged_tally.data()}};
    Exec::for_each_tile_dev("density", d_live(), m_bound, f.win.bytes(), f);
  }
  // The density pass, listing each particle's neighbours for the force pass with kList
  // (performance.neighbor_list).
  template <int kList>
  void density_pass(const ParticleView& P, bool fast_only) {
    const DensityPassT<kList> d{P, {grid_view(0), grid_view(1)}, m_bview, m_consts, m_gnorm.data(), pack()};
    if (fast_only)  // FastListPass's list (a second step that kept the sort)
      fast_pass("density", d);
    else
      team_pass("density", d);
  }
  // The force pass (Eqs. 1-3, 6, 8), reading the density pass's neighbour list with kList;
  // with `fused` each particle is integrated at its end (ForcesIntegratePassT).
  // With fast_only (the second step of a multi-rate pair) only the particles that are
  // not slow are summed: with `listed` over FastListPass's list (a second step that kept
  // the sort, whose density pass listed the neighbours with the same lanes), otherwise,
  // after a sort, by FastOnly with the density pass's lanes.
  template <int kList>
  void forces_pass(const ParticleView& P, const IntegratePass& integ, bool fused, bool fast_only, bool listed) {
    const ForcesPassT<kList> f{P, {grid_view(0), grid_view(1)}, m_bview, m_consts, m_acc.data(), m_gnorm.data(), pack()};
    using FI = ForcesIntegratePassT<ForcesPassT<kList>>;
    if (fused && fast_only && listed)
      fast_pass("forces and integrate", FI{f, integ});  // FastListPass drifted the slow ones
    else if (fused && fast_only)
      team_pass("forces and integrate", FastOnly<FI, true>{FI{f, integ}});
    else if (fused)
      team_pass("forces and integrate", FI{f, integ});
    else if (fast_only && listed)
      fast_pass("forces", f);
    else if (fast_only)
      team_pass("forces", FastOnly<ForcesPassT<kList>, false>{f});
    else
      team_pass("forces", f);
  }
  // A density or force pass over the particles FastListPass listed (the second step of a
  // multi-rate pair), with substep_lanes() lanes each.
  template <class F>
  void fast_pass(const char* name, const F& f) {
    Exec::for_each_team_dev(name, m_fast_count.data(), m_bound, substep_lanes(), OverList<F>{f, m_fast.data()},
                            team_last_first());
  }
  // performance.substep_lanes: lanes per particle of the second steps' passes, which sum
  // only the fast particles (about an eighth of split_merge's); "auto": 32 on the CUDA
  // backend (within the neighbour list's slots; H200, 40th session: split_merge 0.1204,
  // 0.1143 and 0.1126 ms/step with 8, 16 and 32), lanes() on the CPU.
  int substep_lanes() const {
    int l = m_scene.substep_lanes > 0 ? m_scene.substep_lanes : (Exec::backend == Backend::Cuda ? 32 : lanes());
    if (use_list())
      while (l > 1 && m_list_slots / l < 4) l /= 2;  // at least 4 slots per lane
    return l;
  }
  // performance.heavy_lanes (adaptive worlds): threads per particle for the particles
  // whose level-1 search widens next to fine ones (CrossingTest), in a launch of their
  // own; 0 = one launch for all with lanes().
  int heavy_lanes() const { return m_adaptive ? m_scene.heavy_lanes : 0; }
  CrossingTest crossing_test() const {
    return CrossingTest{m_consts.level1_near, m_consts.level0_geom, m_consts.level_h[1], m_consts.gather_reach};
  }
  // A density or force pass (a team functor) over the live particles: one launch with
  // lanes(), or with heavy_lanes the listed particles apart with more lanes.
  template <class F>
  void team_pass(const char* name, const F& f) {
    const bool last = team_last_first();
    if (heavy_lanes() <= 0) {
      Exec::for_each_team_dev(name, d_live(), m_bound, lanes(), f, last, m_order);
      return;
    }
    Exec::for_each_team_dev(name, d_live(), m_bound, lanes(), SkipListed<F>{f, m_posh.data(), crossing_test()}, last,
                            m_order);
    Exec::for_each_team_dev(name, m_heavy_count.data(), m_bound, heavy_lanes(), OverList<F>{f, m_heavy.data()}, last);
  }
  // performance.team_order: the density and force passes start from the last particle,
  // "auto" in adaptive worlds: the sort puts the level-1 particles last, and their
  // searches are the widest, so their blocks then start first and the level-0 ones fill
  // the end of the launch (H100: split_merge 0.2762 against 0.2895 ms/step; low_res,
  // dam_break_pillar and the 4M scene lose 1.1-1.7 % with it and high_res is unchanged,
  // so single-scale worlds keep the forward order; bench/RESULTS.md, 27th session).
  bool team_last_first() const { return m_scene.team_order < 0 ? m_adaptive : m_scene.team_order == 1; }
  // performance.team_groups: after the reorder, the order in which the density and force
  // passes take the live particles: first those next to a wall ("walls": their cell has a
  // wall particle within reach, and they walk the wall grid too) or with at least
  // group_min_neighbors neighbours in the last density pass ("neighbors"), then the
  // others, each group in sorted order. In sorted order a warp mixes particles that walk
  // the wall grid with others that wait for them; grouped, a warp's particles have like
  // searches and stay near each other within each group. A particle's sums do not depend
  // on where it runs: the same state bit for bit. No memory of its own: the sort's scratch
  // arrays, free after the reorder, hold the scan and the order (the permutation's
  // array), and with "neighbors" the flags (which read the permutation: they come first).
  // Both store their flags first (a flag pass, then the scan and the scatter read them).
  const int* group_order() {
    uint32_t* perm = m_scene.counting_sort ? m_vals_in.data() : m_vals.data();
    int* ex = reinterpret_cast<int*>(m_scene.counting_sort ? m_vals.data() : m_vals_in.data());
    const int nb = int(m_bound);
    const bool by_nbrs = m_scene.team_groups == 2;
    GroupFlag f{perm, by_nbrs ? m_store.template get<int>(F_NBRS) : nullptr, m_scene.group_min_neighbors,
                m_store.template get<Vec3>(F_POS), m_store.template get<int8_t>(F_LEVEL), m_bview, d_live()};
    // The flags first, stored: "neighbors" reads perm, which the order pass overwrites,
    // and computed inside the scan (CUB over a transform iterator, 20cc984) the walls'
    // flags cost 37 us a step on high_res, against 5 for the flag pass and 10 for a scan
    // of stored ints (H200, bench/RESULTS.md, 30th session).
    int* flag = reinterpret_cast<int*>(m_keys_in.data());
    Exec::for_each("group flags", nb, GroupFlagPass{f, flag});
    f.flag = flag;
    m_order_scanner.exclusive_sum_of(IntsAt{flag}, ex, nb);
    int* order = reinterpret_cast<int*>(perm);
    Exec::for_each_dev("group order", d_live(), m_bound, GroupOrderPass{f, ex, m_counters.data() + C_GROUP, order});
    return order;
  }

  StrategyContext context() {
    StrategyContext c;
    c.P = view();
    c.decision = m_store.template get<int8_t>(F_DECISION);
    c.grids[0] = grid_view(0);
    c.grids[1] = grid_view(1);
    c.bnd = m_bview;
    c.C = m_consts;
    c.live = d_live();
    c.capacity = m_bound;  // live particles are [0, *live) with *live <= m_bound
    c.step = m_steps;
    c.time = m_time;
    c.scene = &m_scene;
    c.camera = camera();
    // Field arrays move at every sort (permute swaps buffers): refresh, no allocation.
    m_field_ptrs.resize(m_store.num_fields());
    for (size_t f = 0; f < m_store.num_fields(); ++f) m_field_ptrs[f] = m_store.raw(int(f));
    c.fields = m_field_ptrs.data();
    c.num_fields = m_field_ptrs.size();
    c.lanes = lanes();
    c.support = m_posh.data();
    return c;
  }

  // Section 5.1: every flagged low-resolution particle becomes eight children.
  void split() {
    const int cap = int(m_capacity);
    ParticleView P = view();
    int* cnt = m_counters.data();
    const float off = float(m_scene.adaptivity.split_offset * m_scene.spacing);
    const float margin = float(m_scene.adaptivity.split_wall_margin * m_scene.spacing);
    SplitFlagPass flag{P, m_store.template get<int8_t>(F_DECISION), m_flags.data(), cnt, int(m_steps),
                       int(m_scene.adaptivity.hysteresis_steps), grid_view(0), off,
                       float(m_scene.adaptivity.split_clearance * m_scene.spacing), m_consts.solids, margin};
    Exec::for_each("split flags", cap, flag);
    m_scanner.exclusive_sum(m_flags.data(), m_offsets.data(), cap, cnt + C_NSPLIT);
    // Copy/Zero-policy fields first (they read the parent before anything changes).
    for (size_t f = 0; f < m_store.num_fields(); ++f) {
      const FieldDesc& d = m_store.desc(int(f));
      if (d.split == SplitPolicy::Core) continue;
      bool zero = d.split == SplitPolicy::Zero;
      unsigned char* data = static_cast<unsigned char*>(m_store.raw(int(f)));
      switch (field_type_bytes(d.type)) {
        case 1: Exec::for_each("split copy", cap, SplitCopyField<1>{data, m_flags.data(), m_offsets.data(), cnt, cap, zero}); break;
        case 4: Exec::for_each("split copy", cap, SplitCopyField<4>{data, m_flags.data(), m_offsets.data(), cnt, cap, zero}); break;
        case 8: Exec::for_each("split copy", cap, SplitCopyField<8>{data, m_flags.data(), m_offsets.data(), cnt, cap, zero}); break;
        default: Exec::for_each("split copy", cap, SplitCopyField<12>{data, m_flags.data(), m_offsets.data(), cnt, cap, zero}); break;
      }
    }
    SplitPass sp{P, m_flags.data(), m_offsets.data(), cnt, m_next_id.data(), cap, off, int(m_steps),
                 m_consts.solids, margin};
    Exec::for_each("split", cap, sp);
    Exec::for_each("split commit", 1, SplitCommit{cnt, m_next_id.data(), cap});
  }

  // Section 5.2 / Fig. 3: merging by grid cells with numParticles, cellOwner, newLowID.
  void merge() {
    const int cap = int(m_capacity);
    const uint32_t ncells = m_geom[1].ncells();
    ParticleView P = view();
    int* cnt = m_counters.data();
    Exec::fill_bytes(m_num_particles.data(), 0, sizeof(int) * ncells);
    Exec::fill_bytes(m_cell_owner.data(), 0x7f, sizeof(int) * ncells);
    Exec::fill_bytes(m_new_low_id.data(), 0xff, sizeof(int) * ncells);
    MergeCountPass count{P, m_store.template get<int8_t>(F_DECISION), m_keys.data(), m_geom[1], m_num_particles.data(),
                         m_cell_owner.data(), m_eligible.data(), cnt, int(m_steps),
                         int(m_scene.adaptivity.hysteresis_steps)};
    Exec::for_each("merge count", cap, count);
    MergeOwnerFlagPass own{m_eligible.data(), m_keys.data(), m_geom[1], m_num_particles.data(), m_cell_owner.data(),
                           m_flags.data()};
    Exec::for_each("merge owners", cap, own);
    m_scanner.exclusive_sum(m_flags.data(), m_offsets.data(), cap, cnt + C_NMERGE);
    for (size_t f = kNumCoreFields; f < m_store.num_fields(); ++f) {
      const FieldDesc& d = m_store.desc(int(f));
      int mode = d.merge == MergePolicy::Zero ? 0 : (d.merge == MergePolicy::Average && d.type == FieldType::F32 ? 1 : 2);
      unsigned char* data = static_cast<unsigned char*>(m_store.raw(int(f)));
      const int* fl = m_flags.data();
      const int* of = m_offsets.data();
      switch (field_type_bytes(d.type)) {
        case 1: Exec::for_each("merge field", cap, MergeFieldPass<1>{data, fl, of, m_eligible.data(), m_keys.data(), cell_first(), cell_last(), cnt, cap, mode}); break;
        case 4: Exec::for_each("merge field", cap, MergeFieldPass<4>{data, fl, of, m_eligible.data(), m_keys.data(), cell_first(), cell_last(), cnt, cap, mode}); break;
        case 8: Exec::for_each("merge field", cap, MergeFieldPass<8>{data, fl, of, m_eligible.data(), m_keys.data(), cell_first(), cell_last(), cnt, cap, mode}); break;
        default: Exec::for_each("merge field", cap, MergeFieldPass<12>{data, fl, of, m_eligible.data(), m_keys.data(), cell_first(), cell_last(), cnt, cap, mode}); break;
      }
    }
    MergeInitPass init{P, m_flags.data(), m_offsets.data(), m_eligible.data(), m_keys.data(), cell_first(),
                       cell_last(), m_geom[1], m_new_low_id.data(), cnt, m_next_id.data(), cap,
                       m_consts.level_h[0], int(m_steps)};
    Exec::for_each("merge init", cap, init);
    MergeMarkPass mark{P, m_eligible.data(), m_keys.data(), m_geom[1], m_new_low_id.data()};
    Exec::for_each("merge mark", cap, mark);
    Exec::for_each("merge commit", 1, MergeCommit{cnt, m_next_id.data(), cap});
  }

  // Steps 1-3 of a step: cell keys, sort, cell ranges, reorder of every field.
  std::chrono::steady_clock::time_point rebuild() {
    auto t0 = now();
    // 1. cell keys (removed particles get the invalid key) and particles per cell, sort.
    Exec::fill_bytes(m_cell_off.data(), 0, sizeof(int) * (m_num_keys + 1));
    if (m_adaptive) Exec::fill_bytes(m_level1_near.data(), 0, m_geom[0].ncells());
    KeysPass keys{m_store.template get<Vec3>(F_POS), m_store.template get<int8_t>(F_LEVEL),
                  m_store.template get<int8_t>(F_STATE), m_store.template get<float>(F_BLEND),
                  m_keys_in.data(), m_vals_in.data(), {m_geom[0], m_geom[1]}, d_total(), m_invalid_key,
                  m_cell_off.data(), m_adaptive ? m_level1_near.data() : nullptr, m_scene.cells_per_h,
                  m_scene.counting_sort > 0};
    const int nb = int(m_bound);  // >= the total count on the device
    Exec::for_each("cell keys", nb, keys);
    // The radix sort orders the keys here; the counting sort (performance.sort) places the
    // particles after the scan below, whose offsets it needs.
    if (!m_scene.counting_sort)
      m_sorter.sort_pairs(m_keys_in.data(), m_vals_in.data(), m_keys.data(), m_vals.data(), nb, m_key_bits);
    auto t1 = lap(t0, m_times.keys_sort);
    // 2. dense offsets of both grids by an exclusive scan of the counts (cell k holds
    // [off[k], off[k + 1]) of the sorted order); the total is the live count.
    m_cell_scanner.exclusive_sum_in_place(m_cell_off.data(), int(m_num_keys) + 1);
    const uint32_t* perm = m_vals.data();
    if (m_scene.counting_sort) {
      // Each particle to its cell's offset plus its rank (CountingPlacePass), then ordered
      // within the cell by index; its time counts as the sort's.
      t1 = lap(t1, m_times.cells);
      Exec::for_each("counting place", nb,
                     CountingPlacePass{m_keys_in.data(), m_vals_in.data(), m_cell_off.data(), d_total(), m_vals.data()});
      Exec::for_each("counting order", nb,
                     CountingStablePass{m_keys_in.data(), m_vals.data(), m_cell_off.data(), d_total(), m_invalid_key,
                                        m_keys.data(), m_vals_in.data()});
      perm = m_vals_in.data();
    }
    // The live count (and, once the reorder has compacted, the total), after the placement,
    // which reads the old total. The reorder reads neither: it moves the host bound's entries.
    Exec::for_each("live counts", 1, LiveCountsPass{m_cell_off.data() + m_num_keys, d_live(), d_total()});
    auto t2 = lap(t1, m_scene.counting_sort ? m_times.keys_sort : m_times.cells);
    // 3. reorder every registered field into cell order (compacts removed particles).
    m_store.permute(perm, nb);
    if (m_scene.team_groups > 0) m_order = group_order();  // reads perm, then overwrites it
    return lap(t2, m_times.reorder);
  }

  // --- checkpoint state (issue 9) ---
  // Saved: every registered field over [0, total) in its current order, the counters,
  // the next id, the step, the grid cell ranges and the gradient normalisation of the
  // last step (object_forces() reads both before the next rebuild). Everything else is
  // rebuilt by the next step before it is read.
  WorldState save_state() override {
    Exec::sync();
    WorldState s;
    s.steps = m_steps;
    s.time = m_time;
    s.capacity = int64_t(m_capacity);
    const int n = total_count();
    s.total = n;
    for (size_t f = 0; f < m_store.num_fields(); ++f) {
      const FieldDesc& d = m_store.desc(int(f));
      const int b = int(field_type_bytes(d.type));
      const bool on = m_store.field_enabled(int(f));  // a field this world does not hold: no values
      s.fields.push_back(state_array(d.name, int(d.type), b, m_store.raw(int(f)), on ? size_t(n) : 0));
    }
    s.internal.push_back(state_array("counters", -1, 4, m_counters.data(), kNumCounters));
    s.internal.push_back(state_array("next_id", -1, 8, m_next_id.data(), 1));
    s.internal.push_back(state_array("gnorm", -1, 4, m_gnorm.data(), size_t(n)));
    s.internal.push_back(state_array("cell_off", -1, 4, m_cell_off.data(), size_t(m_num_keys) + 1));
    // Multi-rate, after a first step that keeps its sort for the second: the packed
    // positions, which hold where the particles were sorted, so that the resumed second
    // step measures the same skin (SkinPackPass). Not where this world was restored from a
    // checkpoint without them and has not stepped since: its posh is stale then.
    if (m_sort_reusable && !m_skin_restored) s.internal.push_back(state_array("posh", -1, 16, m_posh.data(), size_t(n)));
    return s;
  }

  void restore_state(const WorldState& s) override {
    auto mismatch = [&](const std::string& what) {
      throw ConfigError("checkpoint does not match this scene: " + what +
                        " (resume with the scene the checkpoint was written with)");
    };
    if (s.capacity != int64_t(m_capacity))
      mismatch("particle capacity " + std::to_string(s.capacity) + " vs " + std::to_string(m_capacity));
    if (s.total < 0 || s.total > int64_t(m_capacity))
      mismatch("particle count " + std::to_string(s.total) + " outside [0, " + std::to_string(m_capacity) + "]");
    if (s.fields.size() != m_store.num_fields())
      mismatch(std::to_string(s.fields.size()) + " particle fields vs " + std::to_string(m_store.num_fields()) +
               " registered (a different strategy set?)");
    const size_t n = size_t(s.total);
    for (size_t f = 0; f < s.fields.size(); ++f) {
      const FieldDesc& d = m_store.desc(int(f));
      const StateArray& a = s.fields[f];
      if (a.name != d.name || a.type != int(d.type) || size_t(a.elem_bytes) != field_type_bytes(d.type))
        mismatch("field " + std::to_string(f) + " is '" + a.name + "', expected '" + d.name + "'");
      // A field this world does not hold (the adaptivity fields of a single-scale world)
      // takes no values; checkpoints written before such fields were left out carry
      // them, and they are ignored.
      if (!m_store.field_enabled(int(f))) continue;
      if (a.count() != n) mismatch("field '" + a.name + "' has " + std::to_string(a.count()) + " values");
      Exec::from_host(m_store.raw(int(f)), a.bytes.data(), a.bytes.size());
    }
    // Copies the saved array `name` into dst; false where an optional one is missing.
    auto internal = [&](const char* name, void* dst, size_t count, int elem, bool required = true) {
      for (const StateArray& a : s.internal)
        if (a.name == name) {
          if (a.elem_bytes != elem || a.count() != count)
            mismatch(std::string("array '") + name + "' has " + std::to_string(a.count()) + " values, expected " +
                     std::to_string(count));
          Exec::from_host(dst, a.bytes.data(), a.bytes.size());
          return true;
        }
      if (required) mismatch(std::string("array '") + name + "' is missing");
      return false;
    };
    internal("counters", m_counters.data(), kNumCounters, 4);
    internal("next_id", m_next_id.data(), 1, 8);
    internal("gnorm", m_gnorm.data(), n, 4);
    internal("cell_off", m_cell_off.data(), size_t(m_num_keys) + 1, 4);
    if (total_count() != int(n)) mismatch("counter of particles differs from the field length");
    m_steps = s.steps;
    m_time = double(m_steps) * m_scene.dt;  // as step() computes it
    m_bound = launch_bound(int(n));
    m_total_hint = std::max<int64_t>(int64_t(n), 1);
    m_guard_pending = false;
    // Multi-rate: a checkpoint after a first step that made no decision resumes with a
    // second step that keeps the sort, as the run would have: the order, the cell offsets,
    // the densities and gradient normalisation are saved; the slow particles' packed
    // record, which that step reads, is packed again from them (PackAuxPass, the density
    // pass's own packing). The resumed run is the same bit for bit.
    m_sort_reusable = m_multi_rate && m_steps % 2 == 1 && !deciding_at(m_steps - 1) && m_skin[0] > 0.f;
    if (m_sort_reusable && n > 0)
      Exec::for_each("pack aux", int(n), PackAuxPass{view(), m_gnorm.data(), pack()});
    // That step measures its skin from the packed positions of the sort (SkinPackPass),
    // which the checkpoint saves. One written before they were saved resumes with the
    // bound multi_rate_skin() as the skin instead: as exact, a wider search, and sums
    // that may differ in the last bits from the uninterrupted run's.
    m_skin_restored = m_sort_reusable && !internal("posh", m_posh.data(), n, 16, false);
    if (m_skin_restored) {
      const uint32_t bits[2] = {bits_of_float(m_skin[0]), bits_of_float(m_skin[1])};
      Exec::from_host(m_skin_dev.data(), bits, sizeof bits);
    }
    drop_graphs();
    Exec::sync();
  }

  // Queues reset, guard pass and capture of the first offender into the device record.
  void launch_guards(const GuardLimits& g) {
    int* rec = m_guard_record.data();
    Exec::for_each("guard reset", 1, GuardResetPass{rec});
    GuardPass pass{m_store.template get<Vec3>(F_POS), m_store.template get<Vec3>(F_VEL),
                   m_store.template get<float>(F_DENSITY), m_store.template get<int8_t>(F_STATE),
                   m_store.template get<float>(F_BLEND), g, rec};
    Exec::for_each_dev("guards", d_total(), m_bound, pass);
    Exec::for_each("guard capture", 1, GuardCapturePass{view(), g, rec});
  }
  static GuardTrip decode_guards(const int* r, int64_t step) {
    GuardTrip t;
    t.offenders = r[0];
    if (r[0] == 0 || r[1] == kGuardNone) {
      t.offenders = 0;
      return t;
    }
    t.step = step;
    t.index = r[1];
    t.reasons_any = r[2];
    t.reasons = r[kGsReasons];
    t.id = int64_t(uint64_t(uint32_t(r[kGsIdLo])) | (uint64_t(uint32_t(r[kGsIdHi])) << 32));
    t.level = r[kGsLevel];
    t.state = r[kGsState];
    for (int a = 0; a < 3; ++a) {
      t.pos[a] = guard_float(r[kGsPos + a]);
      t.vel[a] = guard_float(r[kGsVel + a]);
    }
    t.density = guard_float(r[kGsDensity]);
    t.pressure = guard_float(r[kGsPressure]);
    t.mass = guard_float(r[kGsMass]);
    t.h = guard_float(r[kGsH]);
    t.blend = guard_float(r[kGsBlend]);
    return t;
  }
  GuardTrip check_guards(const GuardLimits& g) override {
    GuardTrip pending = flush_guards();
    if (pending.offenders) return pending;
    launch_guards(g);
    int r[kGuardRecordInts];
    Exec::to_host(r, m_guard_record.data(), sizeof(r));  // synchronises
    return decode_guards(r, m_steps);
  }
  GuardTrip check_guards_lagged(const GuardLimits& g) override {
    GuardTrip prev = flush_guards();
    if (!m_guard_host.host) m_guard_host.allocate(kGuardRecordInts * sizeof(int));
    launch_guards(g);
    Exec::to_host_async(m_guard_host.host, m_guard_record.data(), kGuardRecordInts * sizeof(int));
    Exec::event_record(m_guard_host.event);
    m_guard_pending = true;
    m_guard_step = m_steps;
    return prev;
  }
  GuardTrip flush_guards() override {
    if (!m_guard_pending) return GuardTrip{};
    m_guard_pending = false;
    Exec::event_wait(m_guard_host.event);
    return decode_guards(static_cast<const int*>(m_guard_host.host), m_guard_step);
  }
  static StateArray state_array(const std::string& name, int type, int elem, const void* dev, size_t count) {
    StateArray a;
    a.name = name;
    a.type = type;
    a.elem_bytes = elem;
    a.bytes.resize(count * size_t(elem));
    if (count) Exec::to_host(a.bytes.data(), dev, a.bytes.size());  // dev is null for a field not held
    return a;
  }
  Buffer<int, Exec> m_guard_record;  // GuardPass record (kGuardRecordInts)
  // --- end of checkpoint state (issue 9) ---

  void sync() override { Exec::sync(); }

  FrameSnapshot snapshot() override { return snapshot(kSnapAll); }
  FrameSnapshot snapshot(unsigned fields) override {
    Exec::sync();
    int n = total_count();
    FrameSnapshot f;
    f.time = m_time;
    f.step = m_steps;
    auto vec3 = [&](int field, std::vector<float>& out) {
      auto v = download<Vec3>(field, n);
      out.resize(3 * size_t(n));
      for (int i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) out[3 * size_t(i) + a] = v[i][a];
    };
    if (fields & kSnapPosition) vec3(F_POS, f.position);
    if (fields & kSnapVelocity) vec3(F_VEL, f.velocity);
    if (fields & kSnapDensity) f.density = download<float>(F_DENSITY, n);
    if (fields & kSnapPressure) f.pressure = download<float>(F_PRESSURE, n);
    if (fields & kSnapMass) f.mass = download<float>(F_MASS, n);
    if (fields & kSnapH) f.h = download<float>(F_H, n);
    if (fields & kSnapLevel) f.level = download<int8_t>(F_LEVEL, n);
    f.id = download<int64_t>(F_ID, n);
    if (fields & kSnapNeighbors) f.neighbors = download<int>(F_NBRS, n);
    if (m_scene.adaptivity.enabled) {
      // Removed particles (delete state, Lambda 0) wait for the next sort: drop them.
      f.state = download<int8_t>(F_STATE, n);
      f.blend = download<float>(F_BLEND, n);
      drop_removed(f);
      if (!(fields & kSnapBlendState)) f.state.clear(), f.blend.clear();
    }
    return f;
  }

  StaticSnapshot boundary() override {
    StaticSnapshot s;
    for (int l = 0; l < m_consts.num_levels; ++l) {
      const BoundarySet& B = m_bnd[l];
      auto pos = B.pos.download(B.count);
      auto obj = B.obj.download(B.count);
      for (int i = 0; i < B.count; ++i) {
        for (int a = 0; a < 3; ++a) s.position.push_back(pos[i][a]);
        s.volume.push_back(m_bview.level[l].psi);
        s.object.push_back(obj[i]);
      }
    }
    s.object_names = m_object_names;
    return s;
  }

  WorldStats stats() override {
    // Reduced on the device (core/sim/stats_pass.h): a dozen numbers come back, not the
    // particle arrays. Particles appended this step (split children, merged particles)
    // have no density yet and are only counted; removed ones (delete state, Lambda 0)
    // leave at the next sort and are skipped.
    Exec::fill_bytes(m_stats_acc.data(), 0, sizeof(unsigned long long) * kNumStatsSlots);
    auto& S = m_store;
    StatsView V{S.template get<float>(F_DENSITY), S.template get<int8_t>(F_LEVEL), S.template get<int8_t>(F_STATE),
                S.template get<float>(F_BLEND),   S.template get<int>(F_NBRS),     S.template get<Vec3>(F_VEL),
                d_total(),                        d_live(),                        float(m_scene.rho0),
                m_stats_acc.data()};
    Exec::for_each("statistics", kStatsThreads, StatsCountPass{V});
    Exec::for_each("statistics", kStatsThreads, StatsErrorPass{V});
    unsigned long long a[kNumStatsSlots];
    Exec::to_host(a, m_stats_acc.data(), sizeof(a));
    WorldStats st;
    st.count = int64_t(a[S_KEPT] + a[S_APPENDED]);
    for (int l = 0; l < 2; ++l) st.per_level[l] = int64_t(a[S_LEVEL0 + l]);
    for (int k = 0; k < 3; ++k) st.per_state[k] = int64_t(a[S_STATE0 + k]);
    st.avg_neighbors = a[S_KEPT] ? double(a[S_NB_SUM]) / double(a[S_KEPT]) : 0.0;
    st.max_density_error = float_of_bits(a[S_MAX_ERR]);
    st.max_speed = float_of_bits(a[S_MAX_SPEED]);
    st.mean_density_error = a[S_NIN] ? double(a[S_ERR_SUM]) / 4294967296.0 / double(a[S_NIN]) : 0.0;
    int counters[kNumCounters];
    Exec::to_host(counters, m_counters.data(), sizeof(counters));
    st.splits = counters[C_SPLITS];
    st.merges = counters[C_MERGES];
    // Splits and merges that do not fit are left out whole (SplitCommit keeps the prefix
    // of the requests that fits; nothing half-made is ever read), and the flag stays set:
    // the run stops here, at the next statistics (every output frame of a CLI run).
    if (counters[C_OVERFLOW]) capacity_exceeded();
    return st;
  }
  [[noreturn]] void capacity_exceeded() const {
    throw SimulationError("particle capacity " + std::to_string(m_capacity) +
                          " exceeded by splitting or merging at t = " + std::to_string(m_time) + " s (step " +
                          std::to_string(m_steps) + "); raise adaptivity.capacity_factor (now " +
                          std::to_string(m_scene.adaptivity.capacity_factor) + ")");
  }

  std::vector<double> object_forces() override {
    std::vector<double> out(3 * m_object_names.size(), 0.0);
    for (int l = 0; l < m_consts.num_levels; ++l) {
      BoundarySet& B = m_bnd[l];
      if (B.count == 0) continue;
      BoundaryForcePass k{view(), grid_view(l), m_bview.level[l], m_consts, m_consts.level_h[l], m_gnorm.data(),
                          B.force.data()};
      Exec::for_each("boundary forces", B.count, k);
      auto f = download_raw(B.force.data(), B.count);
      if (B.obj_host.size() != size_t(B.count)) B.obj_host = B.obj.download(B.count);  // static
      for (int b = 0; b < B.count; ++b)
        for (int a = 0; a < 3; ++a) out[3 * B.obj_host[b] + a] += f[b][a];
    }
    return out;
  }


 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point now() const { return Clock::now(); }
  Clock::time_point lap(Clock::time_point t, double& acc) {
    if (!m_timing) return t;
    Exec::sync();
    auto n = Clock::now();
    acc += std::chrono::duration<double, std::milli>(n - t).count();
    return n;
  }

  int* d_total() { return m_counters.data(); }
  int* d_live() { return m_counters.data() + 1; }
  int live_count() {
    int v = 0;
    Exec::to_host(&v, d_live(), sizeof(int));
    return v;
  }
  int total_count() {
    int v = 0;
    Exec::to_host(&v, d_total(), sizeof(int));
    return v;
  }
  // Removes particles in delete state whose Lambda reached 0 (gone at the next sort).
  // Keeps the particles that are not removed, in order, in every array that is present.
  static void drop_removed(FrameSnapshot& f) {
    const size_t n = f.count();
    std::vector<uint8_t> keep(n);
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) k += keep[i] = !is_removed(f.state[i], f.blend[i]);
    if (k == n) return;
    auto compact = [&](auto& v, size_t width) {
      if (v.empty()) return;
      size_t o = 0;
      for (size_t i = 0; i < n; ++i)
        if (keep[i]) {
          for (size_t a = 0; a < width; ++a) v[width * o + a] = v[width * i + a];
          ++o;
        }
      v.resize(width * o);
    };
    compact(f.position, 3);
    compact(f.velocity, 3);
    for (auto* v : {&f.density, &f.pressure, &f.mass, &f.h, &f.blend}) compact(*v, 1);
    compact(f.level, 1);
    compact(f.state, 1);
    compact(f.id, 1);
    compact(f.neighbors, 1);
  }
  template <class T>
  std::vector<T> download(int field, int n) {
    return download_raw(m_store.template get<T>(field), n);
  }
  template <class T>
  std::vector<T> download_raw(const T* dev, int n) {
    std::vector<T> v(n);
    const size_t bytes = sizeof(T) * size_t(n);
    if constexpr (Exec::backend == Backend::Cuda) {
      // Through a pinned staging buffer: a pageable device-to-host copy runs at a few
      // GB/s, and frames and probes download every particle array (issue 8).
      m_stage.ensure(bytes);
      Exec::to_host(m_stage.host, dev, bytes);
      if (bytes) std::memcpy(v.data(), m_stage.host, bytes);
    } else {
      Exec::to_host(v.data(), dev, bytes);
    }
    return v;
  }
  template <class T>
  void upload(int field, const std::vector<T>& v) {
    if (!m_store.field_enabled(field)) return;  // not allocated in this world
    Exec::from_host(m_store.template get<T>(field), v.data(), sizeof(T) * v.size());
  }

  ParticleView view() {
    auto& s = m_store;
    return ParticleView{s.template get<Vec3>(F_POS),     s.template get<Vec3>(F_VEL),   s.template get<float>(F_MASS),
                        s.template get<float>(F_H),      s.template get<float>(F_DENSITY),
                        s.template get<float>(F_PRESSURE), s.template get<int8_t>(F_LEVEL),
                        s.template get<int8_t>(F_STATE), s.template get<float>(F_BLEND),
                        s.template get<int64_t>(F_ID),   s.template get<int>(F_BORN),
                        s.template get<int8_t>(F_SURFACE), s.template get<float>(F_ENERGY),
                        s.template get<int>(F_NBRS)};
  }
  GridView grid_view(int l) {
    GridView v{m_geom[l], nullptr, nullptr, cell_first()};
    v.lanes_take_rows = m_scene.lane_split_rows > 0;  // performance.lane_split (resolved)
    return v;
  }

  // What to change when the grids would need too many cells (the key that sets the
  // particle size, and performance.cells_per_h, which multiplies the level-0 cells).
  static std::string fewer_cells_hint(const SceneConfig& s) {
    std::string h = "shrink [domain]";
    const std::string size = s.target_count > 0 ? "lower resolution.target_count" : "raise resolution.spacing";
    if (s.cells_per_h > 1)
      return h + ", " + size + ", or lower performance.cells_per_h (" + std::to_string(s.cells_per_h) + " now)";
    return h + " or " + size;
  }
  static GridGeom make_geom(const SceneConfig& s, float cell, float margin, uint32_t offset) {
    GridGeom g;
    g.origin = Vec3{float(s.domain_min[0] - margin), float(s.domain_min[1] - margin), float(s.domain_min[2] - margin)};
    g.cell = cell;
    g.inv_cell = 1.f / cell;
    int* n[3] = {&g.nx, &g.ny, &g.nz};
    for (int a = 0; a < 3; ++a) {
      double ext = s.domain_max[a] - s.domain_min[a] + 2.0 * margin;
      if (a == s.up_axis && s.open_top) ext += 2.0 * margin;  // room for splashes above the walls
      const double cells = std::ceil(ext / cell);
      if (!(cells < double(1 << 30)))  // before the conversion to int; the total is checked later
        throw ConfigError(s.file + ": the domain needs " + std::to_string(uint64_t(cells)) + " grid cells along " +
                          "xyz"[a] + "; " + fewer_cells_hint(s));
      *n[a] = std::max(1, int(cells));
    }
    g.key_offset = offset;
    return g;
  }

  // --- embedding API (issue 6) ---
  DeviceArrays device_arrays() override {
    auto& s = m_store;
    return DeviceArrays{s.template get<Vec3>(F_POS),    s.template get<Vec3>(F_VEL),    s.template get<int8_t>(F_LEVEL),
                        s.template get<int64_t>(F_ID),  s.template get<int8_t>(F_STATE), s.template get<float>(F_BLEND),
                        d_total(),                      int64_t(m_capacity)};
  }
  void apply_live_parameters(const SceneConfig& s) override {
    m_scene.gravity = s.gravity;
    m_scene.viscosity = s.viscosity;
    m_scene.artificial_viscosity = s.artificial_viscosity;
    m_scene.adaptivity.merge = s.adaptivity.merge;
    m_scene.adaptivity.decide_interval = s.adaptivity.decide_interval;
    m_scene.end_time = s.end_time;
    m_consts.g = Vec3{float(s.gravity[0]), float(s.gravity[1]), float(s.gravity[2])};
    m_consts.mu = float(s.viscosity);
    m_consts.av_alpha = float(s.artificial_viscosity);
    drop_graphs();  // recorded steps hold the old constants in their kernel arguments
  }
  // --- end embedding API ---

  void init() {
    const SceneConfig& s = m_scene;
    const int levels = s.adaptivity.enabled ? 2 : 1;
    // The grids first: a domain too large for them is refused before any particle is made.
    {
      const float hL = float(s.h());  // the initial state's h_low
      // Grids: level 0 cells of h_L, level 1 cells of h_H, one shared key space.
      // A whole number of low-resolution cells, so that level-1 cell faces fall on the
      // fluid lattice planes: a split parent then sits at the centre of a level-1 cell and
      // its eight children one in each octant (the merge cells of Fig. 3).
      float margin = hL * std::ceil((2.f * hL + float(3 * s.boundary_spacing_ratio * s.spacing)) / hL);
      m_margin = margin;
      // performance.cells_per_h splits the level-0 cells further (h_L / c each way): the
      // cells a search sphere touches then hug it more closely (fewer candidates per
      // neighbour), at the price of more rows. Merging uses the level-1 grid, unchanged.
      m_geom[0] = make_geom(s, hL / float(s.cells_per_h), margin, 0);
      m_geom[1] = levels > 1 ? make_geom(s, 0.5f * hL, margin, m_geom[0].ncells()) : GridGeom{};
      if (levels == 1) {
        m_geom[1] = m_geom[0];  // unused; keeps views valid
      }
      // In 64 bits: GridGeom::ncells() multiplies in 32 and would wrap for a huge domain.
      auto cells64 = [](const GridGeom& g) { return uint64_t(g.nx) * uint64_t(g.ny) * uint64_t(g.nz); };
      uint64_t nkeys = cells64(m_geom[0]) + (levels > 1 ? cells64(m_geom[1]) : 0);
      if (nkeys >= 0x7fffffffull)
        throw ConfigError(s.file + ": the domain needs " + std::to_string(nkeys) + " grid cells; " +
                          fewer_cells_hint(s));
      m_num_keys = uint32_t(nkeys);
      m_invalid_key = m_num_keys;
      m_key_bits = bits_for(m_invalid_key);
    }
    InitialState st = build_initial_state(s);
    const int n0 = int(st.pos.size() / 3);
    double cap = s.adaptivity.enabled ? s.adaptivity.capacity_factor * n0 : n0;
    // The load-time check (capacity_overflow) again with the sampled count: particle
    // indices and the live count are 32-bit ints on both backends.
    const std::string overflow = capacity_overflow(double(n0), s);
    if (!overflow.empty()) throw ConfigError(s.file + ": key 'adaptivity.capacity_factor': " + overflow);
    m_capacity = size_t(std::ceil(cap));
    m_bound = std::max(n0, 1);
    m_total_hint = m_bound;
    m_lanes = s.lanes_per_particle;  // 0: "auto" (lanes())

    float hL = st.h_low;
    m_consts.rho0 = float(s.rho0);
    m_consts.B = float(s.B);
    m_consts.gamma = float(s.gamma);
    m_consts.mu = float(s.viscosity);
    m_consts.av_alpha = float(s.artificial_viscosity);
    m_consts.c0 = float(s.sound_speed);
    m_consts.cohesion = float(s.cohesion);
    m_consts.g = Vec3{float(s.gravity[0]), float(s.gravity[1]), float(s.gravity[2])};
    m_consts.dt = float(s.dt);
    m_consts.vel_alpha = float(s.velocity_limit_alpha);
    m_consts.level_h[0] = hL;
    m_consts.level_h[1] = 0.5f * hL;
    m_consts.num_levels = levels;
    m_consts.level1_near = nullptr;
    m_consts.density_kernel = s.density_kernel;
    m_consts.gather_reach = (s.density_kernel & kMixedGather) ? m_consts.level_h[0] : 0.f;
    m_consts.grad_correction = s.gradient_correction ? 1 : 0;
    SolidSet& S = m_consts.solids;
    auto v3 = [](const Vec3d& a) { return Vec3{float(a[0]), float(a[1]), float(a[2])}; };
    S.tank_lo = v3(s.domain_min);
    S.tank_hi = v3(s.domain_max);
    S.open_top = s.open_top ? 1 : 0;
    S.up = s.up_axis;
    static_assert(kMaxSolids == kMaxObstacles, "the loader's obstacle limit is the solver's");
    if (s.obstacles.size() > size_t(kMaxSolids))
      throw ConfigError(s.file + ": at most " + std::to_string(kMaxSolids) + " [[obstacle]] entries are supported");
    S.count = int(s.obstacles.size());
    for (size_t k = 0; k < s.obstacles.size(); ++k) {
      const Obstacle& o = s.obstacles[k];
      S.s[k] = SolidShape{o.type == Obstacle::Type::Box ? 0 : 1, v3(o.min), v3(o.max), v3(o.base), float(o.radius),
                          float(o.height)};
    }

    m_consts.level0_geom = m_geom[0];

    // Strategies first: they may register particle fields before the store is allocated.
    m_adaptive = s.adaptivity.enabled;
    if (m_adaptive || m_scene.root.has("strategies")) make_strategies();
    // Particle store. A single-scale world never splits, merges or decides, so nothing
    // reads or writes the fields that only serve that: they are not allocated (10 bytes
    // per particle less, and the reorder moves 10 fewer), and the views hold null for them.
    if (!m_adaptive)
      for (int f : {int(F_BORN), int(F_SURFACE), int(F_ENERGY), int(F_DECISION)}) m_store.disable_field(f);
    m_store.allocate(m_capacity);
    m_keys_in.reserve(m_capacity, "sort keys");
    m_vals_in.reserve(m_capacity, "sort values");
    m_keys.reserve(m_capacity, "sorted keys");
    m_vals.reserve(m_capacity, "sorted values");
    // The accelerations between the forces and the integration: only where the two are
    // separate passes (decision steps of adaptive worlds, performance.fuse_integrate off).
    if (m_adaptive || !s.fuse_integrate) m_acc.reserve(m_capacity, "acceleration");
    m_gnorm.reserve(m_capacity, "gradient normalisation");
    m_posh.reserve(m_capacity, "packed neighbour positions");
    // neighbor_list = "row_bits": single-scale worlds (one grid, one lane per particle).
    m_row_bits = SceneConfig::auto_row_bits(s.neighbor_list, Exec::backend == Backend::Cuda, levels > 1,
                                            s.staged_search, s.cells_per_h, s.lanes_per_particle, auto_lanes());
    // The slots ("auto" resolved; on the CUDA backend from the lanes the world starts with:
    // a later total that changes "auto" lanes changes only each lane's share of them).
    m_list_slots = s.neighbor_list_slots(Exec::backend == Backend::Cuda, m_row_bits,
                                         std::max(lanes(), heavy_lanes()), int64_t(m_capacity));
    if (m_list_slots > 0) m_nlist.reserve(m_capacity * size_t(m_list_slots), "neighbour list");
    if (m_row_bits) {
      // The loader's check, for a SceneConfig made in code ("auto" resolves to the bits
      // only where it passes).
      const std::string why = s.row_bits_conflict();
      if (!why.empty()) throw ConfigError(s.file + ": key 'performance.neighbor_list': " + why);
      RowBitsView v;
      if (m_store.scratch_words(v.base, RowBitsView::kWords) < RowBitsView::kWords)
        m_nbits.reserve(m_capacity * RowBitsView::kWords, "neighbour row bits");
    }
    m_velw.reserve(m_capacity, "packed neighbour velocities");
    m_staged_tally.reserve(2, "staged tile counts");
    Exec::fill_bytes(m_staged_tally.data(), 0, 2 * sizeof(unsigned long long));
    m_aux.reserve(m_capacity, "packed neighbour densities");
    m_cell_off.reserve(m_num_keys + 1, "cell offsets");
    m_cell_scanner.reserve(m_num_keys);
    m_scene.team_groups = static_cast<signed char>(SceneConfig::auto_team_groups(m_scene.team_groups, Exec::backend == Backend::Cuda,
                                                                     m_adaptive, n0));
    if (m_scene.team_groups > 0) m_order_scanner.reserve(m_capacity);
    m_counters.reserve(kNumCounters, "counters");
    m_guard_record.reserve(kGuardRecordInts, "guard record");
    m_stats_acc.reserve(kNumStatsSlots, "statistics");
    if (!s.counting_sort) m_sorter.reserve(std::max<size_t>(m_capacity, 1));  // no CUB storage otherwise

    std::vector<Vec3> pos(m_capacity), vel(m_capacity);
    for (size_t i = 0; i < size_t(n0); ++i) {  // 3 i passes 2^31 beyond 715 million particles
      pos[i] = Vec3{st.pos[3 * i], st.pos[3 * i + 1], st.pos[3 * i + 2]};
      vel[i] = Vec3{st.vel[3 * i], st.vel[3 * i + 1], st.vel[3 * i + 2]};
    }
    upload(F_POS, pos);
    upload(F_VEL, vel);
    upload(F_MASS, std::vector<float>(m_capacity, st.mass_low));
    upload(F_H, std::vector<float>(m_capacity, hL));
    upload(F_DENSITY, std::vector<float>(m_capacity, float(s.rho0)));
    upload(F_PRESSURE, std::vector<float>(m_capacity, 0.f));
    upload(F_LEVEL, std::vector<int8_t>(m_capacity, 0));
    upload(F_STATE, std::vector<int8_t>(m_capacity, kStateDefault));
    upload(F_BLEND, std::vector<float>(m_capacity, 1.f));
    std::vector<int64_t> ids(m_capacity);
    std::iota(ids.begin(), ids.end(), int64_t(0));
    upload(F_ID, ids);
    upload(F_BORN, std::vector<int>(m_capacity, 0));
    upload(F_SURFACE, std::vector<int8_t>(m_capacity, 0));
    upload(F_ENERGY, std::vector<float>(m_capacity, 0.f));
    upload(F_NBRS, std::vector<int>(m_capacity, 0));
    upload(F_DECISION, std::vector<int8_t>(m_capacity, kDecideNone));
    for (size_t f = kNumCoreFields; f < m_store.num_fields(); ++f)  // strategies' own fields
      Exec::fill_bytes(m_store.raw(int(f)), 0, field_type_bytes(m_store.desc(int(f)).type) * m_capacity);
    int counts[kNumCounters] = {n0, n0, 0, 0, 0, 0, 0, 0};
    Exec::from_host(m_counters.data(), counts, sizeof(counts));
    m_next_id.upload(std::vector<int64_t>{int64_t(n0)}, "next id");
    // Strategies are built (and their parameters validated) whenever [strategies] is
    // present, also with adaptivity off, so that a typo there is never silently ignored.
    if (m_detector) init_adaptivity();

    init_boundary(st);

    // Grids and a first density evaluation, so that the state at t = 0 is complete.
    rebuild();
    density(view());
    Exec::sync();
    m_times = PhaseTimes{};
  }

  // The strategies named in [strategies] (defaults: the paper's combination) and the
  // work arrays of splitting and merging, all sized once at capacity.
  void make_strategies() {
    const StrategyRegistry& reg = StrategyRegistry::global();
    Params root = m_scene.root;
    // A table without `type`, or no table at all, is the default strategy of its kind
    // (make_*'s default id); a missing table also means that strategy's default parameters.
    auto table = [&](const char* kind) {
      std::optional<Params> st = root.opt_table("strategies");
      std::optional<Params> t = st ? st->opt_table(kind) : std::nullopt;
      if (t) return *t;
      auto node = std::make_shared<ParamNode>();
      node->value = ParamTable{};
      node->loc = SourceLoc{m_scene.file + " (default)", 0, 0};
      return Params(node, std::string("strategies.") + kind, m_scene.file);
    };
    if (reg.ids(StrategyKind::Blending).empty())
      throw ConfigError("no strategies are registered: the program must call register_builtin_strategies()");
    const char *surface = "center_of_mass", *split = "combined", *blending = "cfl_simplified";  // the paper's
    m_detector = reg.make_surface(table("surface"), Exec::backend, surface);
    m_criterion = reg.make_split(table("split"), Exec::backend, split);
    m_blending = reg.make_blending(table("blending"), Exec::backend, blending);
    struct Registrar final : FieldRegistrar {
      ParticleStore<Exec>& store;
      explicit Registrar(ParticleStore<Exec>& s) : store(s) {}
      int add(const FieldDesc& d) override { return store.register_field(d); }
    } registrar(m_store);
    m_detector->register_fields(registrar);
    m_criterion->register_fields(registrar);
    m_blending->register_fields(registrar);
  }

  void init_adaptivity() {
    m_delta_lambda = float(m_scene.adaptivity.delta_lambda);
    m_blending->configure(m_consts, m_delta_lambda);
    if (!m_adaptive) {
      m_consts.vel_alpha = float(m_scene.velocity_limit_alpha);  // single scale: no blending
      return;
    }
    const size_t cap = m_capacity;
    m_flags.reserve(cap, "split/merge flags");
    m_offsets.reserve(cap, "split/merge offsets");
    m_eligible.reserve(cap, "merge eligibility");
    const uint32_t nc = m_geom[1].ncells();
    m_num_particles.reserve(nc, "merge numParticles");
    m_cell_owner.reserve(nc, "merge cellOwner");
    m_new_low_id.reserve(nc, "merge newLowID");
    m_scanner.reserve(cap);
    m_level1_near.reserve(m_geom[0].ncells(), "level-1 occupancy");
    if (m_scene.heavy_lanes > 0) {
      m_heavy.reserve(m_capacity, "heavy particle list");
      m_heavy_count.reserve(1, "heavy particle count");
    }
    m_consts.level1_near = m_level1_near.data();
    if (m_scene.adaptivity.multi_rate) {
      // A second step sums the fast particles only, reading the slow ones' packed density
      // of the first: a scheme that changes densities or runs per-step work cannot split so.
      if (m_blending->changes_density() || m_blending->has_step_hook())
        throw ConfigError(m_scene.file + ": key 'adaptivity.multi_rate': blending scheme '" +
                          std::string(m_blending->id()) +
                          "' changes densities or runs a hook every step, which the second step of a multi-rate "
                          "pair cannot leave out for the slow particles; use strategies.blending.type = "
                          "\"cfl_simplified\", or set adaptivity.multi_rate = false");
      m_multi_rate = true;
      m_fast.reserve(m_capacity, "multi-rate fast list");
      m_fast_count.reserve(1, "multi-rate fast count");
      m_skin_dev.reserve(2, "multi-rate skin");
      Exec::fill_bytes(m_skin_dev.data(), 0, 2 * sizeof(uint32_t));
      for (int l = 0; l < 2; ++l) m_skin[l] = multi_rate_skin(l);
    }
  }

  // Boundary sets, one per level, each sorted once into its own grid (cells h_l).
  void init_boundary(const InitialState& st) {
    m_object_names = st.object_names;
    for (int l = 0; l < m_consts.num_levels; ++l) {
      BoundarySet& B = m_bnd[l];
      const int n = int(st.bpos[l].size() / 3);
      B.count = n;
      // Cells of h_l whatever performance.cells_per_h is: the boundary particles fill a thin
      // shell, so most searches find none, and a particle away from the walls then walks 9
      // rows of empty cells instead of about 21 (cells of h_L / 2); the offsets cover the
      // whole domain, 8 times fewer of them (high_res: 29 bytes per fluid particle less).
      // performance.boundary_cells_per_h = 2 halves them (fewer wall candidates per wall
      // neighbour in more rows): 7-17 % slower on an H200 (26th session), so 1 stays.
      B.geom = make_geom(m_scene, m_consts.level_h[l] / float(m_scene.boundary_cells_per_h), m_margin, 0);
      const GridGeom& g = B.geom;
      std::vector<Vec3> bp(n);
      for (size_t i = 0; i < size_t(n); ++i) bp[i] = Vec3{st.bpos[l][3 * i], st.bpos[l][3 * i + 1], st.bpos[l][3 * i + 2]};
      std::vector<uint32_t> key(n), order(n);
      for (int i = 0; i < n; ++i) key[i] = g.key_of(bp[i]);
      std::iota(order.begin(), order.end(), 0u);
      std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
      std::vector<Vec3> sp(n);
      std::vector<int> so(n);
      // Dense offsets only (GridView::off; 4 bytes per cell, not 12 with start/end ranges:
      // the boundary grid covers the whole domain). StrategyContext::bnd grids therefore
      // have no start/end arrays; GridView::for_each_candidate reads the offsets.
      std::vector<uint32_t> off(g.ncells() + 1, 0);
      for (int i = 0; i < n; ++i) {
        sp[i] = bp[order[i]];
        so[i] = st.bobject[l][order[i]];
        ++off[key[order[i]] + 1];
      }
      for (uint32_t k = 0; k < g.ncells(); ++k) off[k + 1] += off[k];
      B.pos.upload(sp, "boundary positions");
      B.obj.upload(so, "boundary objects");
      B.off.upload(off, "boundary grid offsets");
      B.force.reserve(std::max(n, 1), "boundary forces");
      BoundaryLevel& V = m_bview.level[l];
      V.pos = B.pos.data();
      V.object = B.obj.data();
      V.grid = GridView{g, nullptr, nullptr, B.off.data()};
      V.count = n;
      if (m_scene.boundary_skip) {
        // The largest support that searches this level's walls: h_l, or for fine particles
        // with the "gather" supports up to h_L (GatherSupportPass).
        const float rmax = (l == 1 && (m_consts.density_kernel & kMixedGather)) ? m_consts.level_h[0] : m_consts.level_h[l];
        B.near.upload(near_flags(g, key, rmax), "boundary near flags");
        V.near = B.near.data();
      }
      // Boundary volume. Akinci et al. 2012 set psi_b = 1 / sum_k W_bk over boundary
      // neighbours; walls here are lattices at least h_l thick, for which that sum is the
      // same for every interior wall particle, but Akinci's per-particle sum over-estimates
      // the outermost layers (their neighbourhood is cut off) and over-counts density near
      // walls and in corners. So psi is one number per level, calibrated so that a resting
      // fluid lattice next to a planar wall has exactly rest density (docs/physics.md).
      const double dx_l = m_scene.spacing * (l == 0 ? 1.0 : 0.5);
      V.psi = float(wall_volume(dx_l, m_consts.level_h[l], m_scene.boundary_spacing_ratio * dx_l,
                                m_consts.density_kernel));
    }
    if (m_consts.num_levels == 1) m_bview.level[1] = m_bview.level[0];  // unused; keeps views valid
  }

 protected:
  SceneConfig m_scene;
  SphConsts m_consts{};
  ParticleStore<Exec> m_store;
  size_t m_capacity = 0;
  int64_t m_total_hint = 1;  // the particle total at the last host read (lanes())
  int64_t m_bound = 1;  // host upper bound of the particle total (<= capacity), see step()
  int m_lanes = 1;      // threads per particle in the density and force passes
  GridGeom m_geom[2];
  uint32_t m_num_keys = 0, m_invalid_key = 0;
  int m_key_bits = 32;
  Buffer<uint32_t, Exec> m_keys_in, m_vals_in, m_keys, m_vals;
  Buffer<Vec3, Exec> m_acc;
  Buffer<float, Exec> m_gnorm;
  Buffer<Vec4, Exec> m_posh, m_velw, m_aux;  // NeighborPack, rebuilt every step
  Buffer<uint32_t, Exec> m_nlist;            // NeighborPack::list (performance.neighbor_list)
  Buffer<unsigned long long, Exec> m_staged_tally;  // staged_counts()
  int m_list_slots = 0;                      // its slots per particle ("auto" resolved), 0: off
  Buffer<uint32_t, Exec> m_nbits;            // NeighborPack::bits where the scratch lacks words
  bool m_row_bits = false;                   // performance.neighbor_list = "row_bits"
  Buffer<int, Exec> m_counters;
  Buffer<unsigned long long, Exec> m_stats_acc;  // StatsSlot
  RadixSorter<Exec> m_sorter;
  Scanner<Exec> m_scanner;
  Scanner<Exec> m_order_scanner;               // performance.team_groups
  const int* m_order = nullptr;                // its order of the team passes, or null
  Scanner<Exec> m_cell_scanner;                // dense cell offsets (GridView::off)
  // Per key plus one: the keys pass counts particles per cell into it, and an exclusive
  // scan in place turns the counts into offsets, the last entry the live count.
  Buffer<int, Exec> m_cell_off;
  // Cell k of the fluid grids holds [off[k], off[k + 1]) of the sorted order: as start
  // and end arrays, cell_first()[k] and cell_last()[k] (the merge passes read them so).
  const uint32_t* cell_first() const { return reinterpret_cast<const uint32_t*>(m_cell_off.data()); }
  const uint32_t* cell_last() const { return cell_first() + 1; }
  // adaptivity
  bool m_adaptive = false;
  float m_delta_lambda = 0.02f;
  std::unique_ptr<SurfaceDetector> m_detector;
  std::unique_ptr<SplitCriterion> m_criterion;
  std::unique_ptr<BlendingScheme> m_blending;
  Buffer<int, Exec> m_flags, m_offsets, m_num_particles, m_cell_owner, m_new_low_id;
  Buffer<int8_t, Exec> m_eligible;  // merge: 1 where a particle was counted in its cell
  Buffer<int64_t, Exec> m_next_id;
  Buffer<uint8_t, Exec> m_level1_near;
  Buffer<int, Exec> m_heavy, m_heavy_count;  // performance.heavy_lanes (HeavyListPass)
  std::vector<void*> m_field_ptrs;  // for StrategyContext::fields
  // boundary
  struct BoundarySet {
    int count = 0;
    GridGeom geom;
    Buffer<Vec3, Exec> pos, force;
    Buffer<int, Exec> obj;
    std::vector<int> obj_host;  // host copy of obj (object_forces())
    Buffer<uint32_t, Exec> off;  // dense cell offsets of the boundary grid
    Buffer<uint8_t, Exec> near;  // BoundaryLevel::near (performance.boundary_skip)
  };
  BoundarySet m_bnd[2];
  BoundaryView m_bview;
  float m_margin = 0;
  std::vector<std::string> m_object_names;

  double m_time = 0;
  int64_t m_steps = 0;
  bool m_timing = false;
  PhaseTimes m_times;
  std::optional<CameraState> m_camera;  // host override of the scene camera
  // Lagged guard reads: a pinned host copy of the record and the event of its copy.
  struct PinnedRecord {
    void* host = nullptr;
    void* event = nullptr;
    void allocate(size_t bytes) {
      host = Exec::alloc_pinned(bytes, "guard record (host)");
      event = Exec::event_create();
    }
    ~PinnedRecord() {
      Exec::free_pinned(host);
      Exec::event_destroy(event);
    }
  } m_guard_host;
  // Pinned host staging for downloads (download()), grown to the largest one.
  struct PinnedStage {
    void* host = nullptr;
    size_t bytes = 0;
    void ensure(size_t b) {
      if (b <= bytes) return;
      Exec::free_pinned(host);
      host = nullptr;
      bytes = 0;
      host = Exec::alloc_pinned(b, "download staging (host)");
      bytes = b;
    }
    ~PinnedStage() { Exec::free_pinned(host); }
  } m_stage;
  bool m_guard_pending = false;
  int64_t m_guard_step = 0;
  // Recorded steps and keys seen once (step_from_graph), destroyed with the world.
  std::vector<GraphEntry> m_graphs;
  std::vector<const void*> m_graph_key;
  uint64_t m_graph_clock = 0;
  bool m_graph_broken = false;  // a recording or graph launch failed (step() refuses)
  int64_t m_graph_records = 0, m_graph_replays = 0;
};

}  // namespace sph
