// A CPU model of the adaptive scenes' neighbour walks (32nd session): where split_merge's
// density and force passes spend their candidate iterations, and what finer search
// cells and whole rows per lane (performance.lane_split) would change. It runs a scene on the CPU backend for STEPS
// steps, then, for every particle and both grids, walks the rows of cells the engine's
// search walks (GridView::row_walk / next_row: the box cell_of(x -+ r), rows culled by
// the sphere and trimmed to its chord; radius max(h_i, h_level) as fluid_search_radius),
// and counts rows, candidates and neighbours (|x_i - x_j| < max(h_i, h_j)). A level-0
// particle walks the level-1 grid only where a level-1 particle lies within h_L of its
// level-0 cell (SphConsts::level1_near).
//
// Cost model of a team of T lanes (performance.lanes_per_particle; 4 in split_merge),
// whose lanes run in step: "interleaved" (the default: lane l takes candidates l, l + T,
// ... of every row) costs the team CULL (the culling arithmetic) for every row of the
// box, and LOAD (the row's range) plus ceil(n / T) for every row the sphere reaches;
// "rows" (performance.lane_split = "rows": the box's rows dealt out T at a time before
// culling, lane l culling and taking the row at place l, whole) costs per group of T rows
// one CULL, one LOAD where any of them is reached, and its longest row's n. CULL and LOAD
// are in candidate iterations (default 1 each). A warp holds 32 / T consecutive particles
// of the sorted order (level-0 cells first, then level-1 cells; the engine hands them out
// from the last, which shifts the warps' boundaries) and lasts as long as its busiest
// team; the sum over warps is the model's pass cost. It reports level-0 cells of h_L and
// h_L / 2 and level-1 cells of h_H and h_H / 2. A model: it ignores the wall grids, the
// border cells (never culled in the engine), the pair body, the loads' coalescing, and
// marks level1_near over 3 x 3 x 3 cells of h_L on a grid of its own (the engine marks
// within h_L of each level-0 cell).
//   build/bench/adaptive_model SCENE STEPS [KEY=VALUE ...]   (env CULL=1, LOAD=1, LANES=4)
// The state after STEPS steps is kept in $WARP_MODEL_DIR (default /tmp) for the next call.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bench/model_state.h"
#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
using namespace sph;

namespace {

struct Grid {
  float cell = 1.f, lo[3] = {0, 0, 0};
  int n[3] = {1, 1, 1};
  std::vector<int> pre;   // exclusive prefix of the cell counts (dense, x fastest)
  std::vector<int> ord;   // particle indices in cell order
  int cidx(float v, int a) const {
    int c = int(std::floor((v - lo[a]) / cell));
    return c < 0 ? 0 : (c >= n[a] ? n[a] - 1 : c);
  }
  size_t lin(int x, int y, int z) const { return (size_t(z) * n[1] + y) * n[0] + x; }
};

// The particles `who` (indices into pos) filed in cells of `cell` over the bounding box
// of all particles, padded by `pad` cells.
Grid build(const std::vector<float>& pos, const std::vector<int>& who, float cell, int pad) {
  Grid g;
  g.cell = cell;
  float hi[3] = {-1e30f, -1e30f, -1e30f};
  for (int a = 0; a < 3; ++a) g.lo[a] = 1e30f;
  const size_t np = pos.size() / 3;
  for (size_t i = 0; i < np; ++i)
    for (int a = 0; a < 3; ++a) g.lo[a] = std::min(g.lo[a], pos[3 * i + a]), hi[a] = std::max(hi[a], pos[3 * i + a]);
  for (int a = 0; a < 3; ++a) {
    g.lo[a] -= pad * cell;
    g.n[a] = int((hi[a] - g.lo[a]) / cell) + pad + 2;
  }
  const size_t nc = size_t(g.n[0]) * g.n[1] * g.n[2];
  std::vector<int> cnt(nc, 0);
  std::vector<size_t> key(who.size());
  for (size_t k = 0; k < who.size(); ++k) {
    const int i = who[k];
    key[k] = g.lin(g.cidx(pos[3 * i], 0), g.cidx(pos[3 * i + 1], 1), g.cidx(pos[3 * i + 2], 2));
    cnt[key[k]]++;
  }
  g.pre.assign(nc + 1, 0);
  for (size_t c = 0; c < nc; ++c) g.pre[c + 1] = g.pre[c] + cnt[c];
  std::vector<int> fill(g.pre.begin(), g.pre.end() - 1);
  g.ord.resize(who.size());
  for (size_t k = 0; k < who.size(); ++k) g.ord[fill[key[k]]++] = who[k];
  return g;
}

struct Walk {
  double rows = 0, cand = 0, nbrs = 0;
  std::vector<int> row_n;  // candidates per row of the box in walk order, -1 where culled
};

// The engine's row walk of grid g from x with radius r (GridView::row_walk, next_row).
void walk(const Grid& g, const std::vector<float>& pos, const std::vector<float>& h, const float* x, float hi, float r,
          Walk& w) {
  const float rr2 = (r * 1.0001f + 1e-7f) * (r * 1.0001f + 1e-7f);
  int lo[3], up[3];
  for (int a = 0; a < 3; ++a) lo[a] = g.cidx(x[a] - r, a), up[a] = g.cidx(x[a] + r, a);
  for (int cz = lo[2]; cz <= up[2]; ++cz) {
    const float z0 = g.lo[2] + float(cz) * g.cell;
    const float dz = x[2] < z0 ? z0 - x[2] : (x[2] > z0 + g.cell ? x[2] - z0 - g.cell : 0.f);
    for (int cy = lo[1]; cy <= up[1]; ++cy) {
      const float y0 = g.lo[1] + float(cy) * g.cell;
      const float dy = x[1] < y0 ? y0 - x[1] : (x[1] > y0 + g.cell ? x[1] - y0 - g.cell : 0.f);
      const float d2 = dy * dy + dz * dz;
      if (d2 > rr2) {
        w.row_n.push_back(-1);  // culled: its culling is paid all the same
        continue;
      }
      const float rx = std::sqrt(rr2 - d2);
      const int xl = std::max(lo[0], g.cidx(x[0] - rx, 0)), xh = std::min(up[0], g.cidx(x[0] + rx, 0));
      const int s = g.pre[g.lin(xl, cy, cz)], e = g.pre[g.lin(xh, cy, cz) + 1];
      w.rows += 1;
      w.cand += e - s;
      w.row_n.push_back(e - s);
      for (int k = s; k < e; ++k) {
        const int j = g.ord[k];
        const float ex = pos[3 * j] - x[0], ey = pos[3 * j + 1] - x[1], ez = pos[3 * j + 2] - x[2];
        const float hm = std::max(hi, h[j]);
        if (ex * ex + ey * ey + ez * ez < hm * hm) w.nbrs += 1;
      }
    }
  }
}

// A team's cost (its lanes run in step). Interleaved: every lane culls every row of the
// box, and for each row the sphere reaches loads its range and takes a T-th of its
// candidates. Whole rows: the box's rows are dealt out T at a time before culling, so a
// group of T rows costs one culling, one range load where any of them is reached, and
// its longest row's candidates.
double lane_cost_interleaved(const std::vector<int>& rows, int T, double cull, double load) {
  double c = 0;
  for (int n : rows) c += cull + (n >= 0 ? load + double((n + T - 1) / T) : 0.0);
  return c;
}
double lane_cost_row_split(const std::vector<int>& rows, int T, double cull, double load) {
  double c = 0;
  for (size_t k = 0; k < rows.size(); k += size_t(T)) {
    int longest = -1;
    const size_t end = std::min(rows.size(), k + size_t(T));
    for (size_t q = k; q < end; ++q) longest = std::max(longest, rows[q]);
    c += cull + (longest >= 0 ? load + double(longest) : 0.0);
  }
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: adaptive_model SCENE STEPS [KEY=VALUE ...]   (env CULL=1, LOAD=1, LANES=4)\n");
    return 2;
  }
  const std::string scene = argv[1];
  const int steps = std::atoi(argv[2]);
  std::vector<std::string> sets;
  for (int k = 3; k < argc; ++k) sets.push_back(argv[k]);
  const double CULL = getenv("CULL") ? std::atof(getenv("CULL")) : 1.0;
  const double LOAD = getenv("LOAD") ? std::atof(getenv("LOAD")) : 1.0;
  const int T = getenv("LANES") ? std::atoi(getenv("LANES")) : 4;
  if (T < 1 || T > 32 || (T & (T - 1)) != 0) {
    fprintf(stderr, "LANES must be 1, 2, 4, 8, 16 or 32\n");
    return 2;
  }
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig sc;
  try {
    sc = load_scene(scene, sets);
  } catch (const std::exception& e) {
    fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  if (!sc.adaptivity.enabled) {
    fprintf(stderr, "%s: not an adaptive scene (adaptivity.enabled = false)\n", scene.c_str());
    return 2;
  }
  const std::string dump = model_state_path("adaptive_model", sc, steps, sets);
  std::vector<float> pos, h;
  if (FILE* in = fopen(dump.c_str(), "rb")) {
    size_t n = 0;
    if (fread(&n, sizeof n, 1, in) == 1 && n > 0 && n < (size_t(1) << 31)) {
      pos.resize(3 * n);
      h.resize(n);
      if (fread(pos.data(), 4, 3 * n, in) != 3 * n || fread(h.data(), 4, n, in) != n) pos.clear();
    }
    fclose(in);
  }
  if (pos.empty()) {
    auto w = World::create(sc, Backend::Cpu);
    for (int s = 0; s < steps; ++s) {
      w->step();
      if (s % 100 == 0) fprintf(stderr, "step %d of %d\n", s, steps);
    }
    FrameSnapshot f = w->snapshot(kSnapPosition | kSnapH);
    pos = f.position;
    h = f.h;
    const size_t n = h.size();
    if (FILE* o = fopen(dump.c_str(), "wb")) {
      const bool ok = fwrite(&n, sizeof n, 1, o) == 1 && fwrite(pos.data(), 4, 3 * n, o) == 3 * n &&
                      fwrite(h.data(), 4, n, o) == n;
      if (fclose(o) != 0 || !ok) std::remove(dump.c_str());
    }
  } else {
    fprintf(stderr, "state read from %s\n", dump.c_str());
  }
  const int n = int(h.size());
  const float hL = *std::max_element(h.begin(), h.end());
  const float hH = 0.5f * hL;
  std::vector<int> low, high;
  for (int i = 0; i < n; ++i) (h[i] > 0.75f * hL ? low : high).push_back(i);
  printf("%s after %d steps: %zu level-0 and %zu level-1 particles, h_L %.4f, %d lanes, a row's culling %.1f and "
         "range load %.1f candidate iterations\n",
         sc.name.c_str(), steps, low.size(), high.size(), hL, T, CULL, LOAD);
  // level1_near: level-0 particles whose cell of h_L has a level-1 particle within h_L
  // (here: in the 3 x 3 x 3 cells of h_L around it, the engine's reach for r = h_L).
  const Grid gn = build(pos, high, hL, 3);
  std::vector<uint8_t> near(gn.pre.size() - 1, 0);
  for (int i : high) {
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = gn.cidx(pos[3 * i + a], a);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          int q[3] = {c[0] + dx, c[1] + dy, c[2] + dz};
          bool in = true;
          for (int a = 0; a < 3; ++a) in = in && q[a] >= 0 && q[a] < gn.n[a];
          if (in) near[gn.lin(q[0], q[1], q[2])] = 1;
        }
  }
  // The sorted order: level-0 particles by level-0 cell, then level-1 by level-1 cell.
  // c0, c1: level-0 cells of h_L / c0 (performance.cells_per_h), level-1 cells of h_H / c1.
  printf("\n%-28s %8s %13s %13s %13s %13s %13s %13s\n", "class", "count", "rows L0", "cand L0", "nbrs L0", "rows L1",
         "cand L1", "nbrs L1");
  for (int c0 : {1, 2})
    for (int c1 : {1, 2}) {
      const Grid g0 = build(pos, low, hL / float(c0), 3 * c0);
      const Grid g1 = build(pos, high, hH / float(c1), 3 * c1);
      std::vector<int> order(g0.ord);
      order.insert(order.end(), g1.ord.begin(), g1.ord.end());
      // per class: 0 level 0 that skips the level-1 grid, 1 level 0 that walks it, 2 level 1
      double cnt[3] = {0, 0, 0}, rows[3][2] = {}, cand[3][2] = {}, nbr[3][2] = {};
      // cost per particle: [0] both grids interleaved, [1] level-1 rows split, [2] both split
      std::vector<double> cost[3];
      for (auto& c : cost) c.resize(order.size());
      for (size_t t = 0; t < order.size(); ++t) {
        const int i = order[t];
        const float* x = &pos[3 * i];
        const bool fine = h[i] <= 0.75f * hL;
        const bool walks1 = fine || near[gn.lin(gn.cidx(x[0], 0), gn.cidx(x[1], 1), gn.cidx(x[2], 2))];
        const int cls = fine ? 2 : (walks1 ? 1 : 0);
        Walk w0, w1;
        walk(g0, pos, h, x, h[i], std::max(h[i], hL), w0);
        if (walks1) walk(g1, pos, h, x, h[i], std::max(h[i], hH), w1);
        cnt[cls] += 1;
        rows[cls][0] += w0.rows, rows[cls][1] += w1.rows;
        cand[cls][0] += w0.cand, cand[cls][1] += w1.cand;
        nbr[cls][0] += w0.nbrs, nbr[cls][1] += w1.nbrs;
        const double i0 = lane_cost_interleaved(w0.row_n, T, CULL, LOAD), i1 = lane_cost_interleaved(w1.row_n, T, CULL, LOAD);
        cost[0][t] = i0 + i1;
        cost[1][t] = i0 + lane_cost_row_split(w1.row_n, T, CULL, LOAD);
        cost[2][t] = lane_cost_row_split(w0.row_n, T, CULL, LOAD) + lane_cost_row_split(w1.row_n, T, CULL, LOAD);
      }
      printf("level-0 cells of h_L / %d, level-1 cells of h_H / %d\n", c0, c1);
      const char* name[3] = {"  level 0, L1 grid skipped", "  level 0 next to level 1", "  level 1"};
      for (int c = 0; c < 3; ++c) {
        const double k = cnt[c] > 0 ? cnt[c] : 1;
        printf("%-28s %8.0f %13.1f %13.1f %13.1f %13.1f %13.1f %13.1f\n", name[c], cnt[c], rows[c][0] / k,
               cand[c][0] / k, nbr[c][0] / k, rows[c][1] / k, cand[c][1] / k, nbr[c][1] / k);
      }
      // Warps of 32 / T consecutive particles: the busiest team sets a warp's time.
      const int per_warp = 32 / T;
      const char* how[3] = {"rows interleaved (the engine)", "level-1 rows split among lanes",
                            "both grids' rows split among lanes"};
      for (int v = 0; v < 3; ++v) {
        double total = 0, busy = 0;
        for (size_t a = 0; a < order.size(); a += per_warp) {
          double m = 0;
          for (size_t b = a; b < std::min(order.size(), a + per_warp); ++b) m = std::max(m, cost[v][b]), busy += cost[v][b];
          total += m;
        }
        printf("  pass cost, %-36s %.4g warp iterations (teams busy %.0f %%)\n", how[v], total,
               100.0 * busy / (total * per_warp));
      }
    }
  return 0;
}
