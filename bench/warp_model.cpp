// A CPU model of the neighbour walk's warp efficiency on the GPU under several schedules
// of the team passes (performance.team_groups; 28th session). It runs a scene on the
// CPU backend for STEPS steps, then counts, for warps of 32 consecutive particles of
// each schedule, the candidate-loop iterations of a row-synchronous walk: the fluid grid
// (cells of h / 2, the 5 x 5 rows of 5 cells around a particle's cell) and the wall grid
// (cells of h, 3 x 3 rows of 3 cells, walked by particles with a wall particle in their
// 3 x 3 x 3 cells). "active" is the mean number of lanes with a candidate per iteration.
// "body runs" (29th session) counts a warp's iterations of a row where any lane's
// candidate is a neighbour, which is where the pair body runs, against a distance
// pretest per row (the body as often as the row's busiest lane has neighbours) and a
// compact list read in one loop (as often as the warp's busiest lane), and the row
// advances a list of candidate ordinals would need to find its neighbours' rows.
// A model: it does not cull rows by the sphere, and its wall test is tighter than the
// engine's near flags (core/neighbors/near_flags.h).
//   build/bench/warp_model SCENE STEPS [KEY=VALUE ...]
// The state after STEPS steps is kept in $WARP_MODEL_DIR (default /tmp) as
// warp_model_<scene>_<STEPS>.bin and read from there on the next call with the same
// arguments; ENGINE_GRID=1 puts the cells on the engine's grid (the domain's lower
// corner less the margin, clamped at its faces) instead of the particles' bounding box.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <string>
#include <vector>
#include "bench/model_state.h"
#include "core/config/scene.h"
#include "core/sim/world.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"
using namespace sph;
int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: warp_model SCENE STEPS [KEY=VALUE ...]\n");
    return 2;
  }
  std::string scene = argv[1];
  int steps = std::atoi(argv[2]);
  std::vector<std::string> sets;
  for (int k = 3; k < argc; ++k) sets.push_back(argv[k]);
  register_builtin_strategies(StrategyRegistry::global());
  SceneConfig sc = load_scene(scene, sets);
  auto w = World::create(sc, Backend::Cpu);
  FrameSnapshot f;
  const std::string dump = model_state_path("warp_model", sc, steps, sets);
  bool cached = false;
  if (FILE* in = fopen(dump.c_str(), "rb")) {
    size_t n = 0;
    if (fread(&n, sizeof n, 1, in) == 1 && n > 0 && n < (size_t(1) << 31)) {
      f.position.resize(3 * n); f.h.resize(n); f.neighbors.resize(n); f.id.resize(n);
      cached = fread(f.position.data(), 4, 3 * n, in) == 3 * n && fread(f.h.data(), 4, n, in) == n &&
               fread(f.neighbors.data(), 4, n, in) == n;
    }
    fclose(in);
    if (cached) fprintf(stderr, "state read from %s\n", dump.c_str());
    else fprintf(stderr, "%s is not a complete state: running the scene\n", dump.c_str());
  }
  if (!cached) {
    for (int s = 0; s < steps; ++s) {
      w->step();
      if (s % 100 == 0) fprintf(stderr, "step %d\n", s);
    }
    f = w->snapshot(kSnapPosition | kSnapH | kSnapNeighbors);
    size_t n = f.count();
    if (FILE* o = fopen(dump.c_str(), "wb")) {
      const bool ok = fwrite(&n, sizeof n, 1, o) == 1 && fwrite(f.position.data(), 4, 3 * n, o) == 3 * n &&
                      fwrite(f.h.data(), 4, n, o) == n && fwrite(f.neighbors.data(), 4, n, o) == n;
      if (fclose(o) != 0 || !ok) {
        fprintf(stderr, "could not write %s (set WARP_MODEL_DIR to a writable directory)\n", dump.c_str());
        std::remove(dump.c_str());
      }
    }
  }
  const int n = int(f.count());
  float h = f.h[0];
  float cell = h / 2;
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], f.position[3 * i + a]), hi[a] = std::max(hi[a], f.position[3 * i + a]);
  int N[3];
  const bool clampg = getenv("ENGINE_GRID") != nullptr;
  float margin = h * std::ceil((2.f * h + float(3 * sc.boundary_spacing_ratio * sc.spacing)) / h);
  printf("particle extent y %.2f .. %.2f; above the grid top %.2f: %d\n", lo[1], hi[1], float(sc.domain_max[1] + 2 * margin), [&] { int c = 0; for (int i = 0; i < n; ++i) c += f.position[3 * i + 1] > sc.domain_max[1] + 2 * margin; return c; }());
  for (int a = 0; a < 3; ++a) { lo[a] -= 3 * cell; N[a] = int((hi[a] - lo[a]) / cell) + 4; }
  float glo[3]; int G[3];
  for (int a = 0; a < 3; ++a) {
    glo[a] = float(sc.domain_min[a] - margin);
    double ext = sc.domain_max[a] - sc.domain_min[a] + 2.0 * margin + (a == 1 ? 2.0 * margin : 0.0);
    G[a] = int(std::ceil(ext / cell));
  }
  auto cidx = [&](int i, int a) {
    if (!clampg) return int(std::floor((f.position[3 * i + a] - lo[a]) / cell));
    // the engine's clamped cell, shifted by 3 cells of padding for the model's rows
    float t = std::floor((f.position[3 * i + a] - glo[a]) / cell);
    int c = t >= 0.f ? (t < float(G[a] - 1) ? int(t) : G[a] - 1) : 0;
    return c + 3 + int(std::floor((glo[a] - lo[a]) / cell));
  };
  if (clampg) for (int a = 0; a < 3; ++a) N[a] = std::max(N[a], G[a] + 3 + int(std::floor((glo[a] - lo[a]) / cell)) + 4);
  std::vector<uint64_t> key(n);
  for (int i = 0; i < n; ++i) key[i] = (uint64_t(cidx(i, 2)) * N[1] + cidx(i, 1)) * N[0] + cidx(i, 0);
  std::vector<int> ord(n);
  std::iota(ord.begin(), ord.end(), 0);
  std::stable_sort(ord.begin(), ord.end(), [&](int a, int b) { return key[a] < key[b]; });
  // cell counts (dense) -> prefix
  size_t nc = size_t(N[0]) * N[1] * N[2];
  std::vector<int> cnt(nc + 1, 0);
  for (int i = 0; i < n; ++i) cnt[key[i]]++;
  std::vector<int> pre(nc + 1, 0);
  for (size_t c = 0; c < nc; ++c) pre[c + 1] = pre[c] + cnt[c];
  // per sorted particle: candidates per row (25 rows), neighbours
  std::vector<float> sx(3 * n);
  std::vector<int> nb(n);
  for (int t = 0; t < n; ++t) { for (int a = 0; a < 3; ++a) sx[3 * t + a] = f.position[3 * ord[t] + a]; nb[t] = f.neighbors[ord[t]]; }
  std::vector<int> rowc(size_t(n) * 25), rowh(size_t(n) * 25);
  // which of a row's candidates are neighbours (bit c: the c-th candidate of the row; rows
  // of more than 64 candidates count their 64 first): the pair body runs on a warp's
  // iteration c of a row where any lane has a neighbour at c
  std::vector<uint64_t> rowm(size_t(n) * 25);
  for (int t = 0; t < n; ++t) {
    int cx = cidx(ord[t], 0), cy = cidx(ord[t], 1), cz = cidx(ord[t], 2);
    int r = 0;
    for (int dz = -2; dz <= 2; ++dz)
      for (int dy = -2; dy <= 2; ++dy, ++r) {
        size_t a = (size_t(cz + dz) * N[1] + (cy + dy)) * N[0] + (cx - 2), b = a + 5;
        int s = pre[a], e = pre[b];
        rowc[size_t(t) * 25 + r] = e - s;
        int hits = 0;
        uint64_t m = 0;
        for (int j = s; j < e; ++j) {
          float dx = sx[3 * j] - sx[3 * t], dy2 = sx[3 * j + 1] - sx[3 * t + 1], dz2 = sx[3 * j + 2] - sx[3 * t + 2];
          if (dx * dx + dy2 * dy2 + dz2 * dz2 < h * h) {
            ++hits;
            if (j - s < 64) m |= uint64_t(1) << (j - s);
          }
        }
        rowh[size_t(t) * 25 + r] = hits;
        rowm[size_t(t) * 25 + r] = m;
      }
  }
  {  // how far into its rows a particle's neighbours lie (a list of (row, offset) bytes)
    int over[6] = {0};
    for (int t = 0; t < n; ++t) {
      int mx = 0;
      for (int r = 0; r < 25; ++r) {
        uint64_t m = rowm[size_t(t) * 25 + r];
        if (m) mx = std::max(mx, 63 - __builtin_clzll(m));
      }
      for (int b = 2; b < 6; ++b) over[b] += mx >= (1 << b);
    }
    printf("particles with a neighbour at row offset >= 4: %.4f, >= 8: %.4f, >= 16: %.4f, >= 32: %.4f\n",
           double(over[2]) / n, double(over[3]) / n, double(over[4]) / n, double(over[5]) / n);
  }
  // Boundary: cells of h, 9 rows of 3 cells; a particle walks them where a boundary
  // particle lies in its 3x3x3 cells (boundary_skip's near flag, approximately).
  StaticSnapshot B = w->boundary();
  const int nbd = int(B.position.size() / 3);
  float bc = h;
  int M[3];
  float blo[3];
  for (int a = 0; a < 3; ++a) { blo[a] = lo[a] - 2 * bc; M[a] = int((hi[a] - blo[a]) / bc) + 4; }
  auto bcell = [&](float x, int a) { int c = int(std::floor((x - blo[a]) / bc)); return c < 0 ? -1 : c >= M[a] ? -1 : c; };
  size_t nbc = size_t(M[0]) * M[1] * M[2];
  std::vector<int> bcnt(nbc, 0);
  std::vector<std::vector<float>> bpts(nbc);
  for (int b = 0; b < nbd; ++b) {
    int c0 = bcell(B.position[3 * b], 0), c1 = bcell(B.position[3 * b + 1], 1), c2 = bcell(B.position[3 * b + 2], 2);
    if (c0 < 0 || c1 < 0 || c2 < 0) continue;
    size_t k = (size_t(c2) * M[1] + c1) * M[0] + c0;
    bcnt[k]++;
    for (int a = 0; a < 3; ++a) bpts[k].push_back(B.position[3 * b + a]);
  }
  std::vector<int> browc(size_t(n) * 9, 0), browh(size_t(n) * 9, 0);
  std::vector<char> bnear(n, 0);
  int nnear = 0;
  for (int t = 0; t < n; ++t) {
    int c0 = bcell(sx[3 * t], 0), c1 = bcell(sx[3 * t + 1], 1), c2 = bcell(sx[3 * t + 2], 2);
    if (c0 < 1 || c1 < 1 || c2 < 1 || c0 >= M[0] - 1 || c1 >= M[1] - 1 || c2 >= M[2] - 1) continue;
    int tot = 0, r = 0;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy, ++r) {
        int c = 0, hh = 0;
        for (int dx = -1; dx <= 1; ++dx) {
          size_t k = (size_t(c2 + dz) * M[1] + (c1 + dy)) * M[0] + (c0 + dx);
          c += bcnt[k];
          for (size_t q = 0; q < bpts[k].size(); q += 3) {
            float ex = bpts[k][q] - sx[3 * t], ey = bpts[k][q + 1] - sx[3 * t + 1], ez = bpts[k][q + 2] - sx[3 * t + 2];
            if (ex * ex + ey * ey + ez * ez < h * h) ++hh;
          }
        }
        browc[size_t(t) * 9 + r] = c;
        browh[size_t(t) * 9 + r] = hh;
        tot += c;
      }
    if (tot > 0) { bnear[t] = 1; ++nnear; }
  }
  // The engine's flags (near_flags: a wall particle within ceil(h / cell) + 1 = 2 cells
  // along each axis): the particles that walk the wall grid's rows, found or not.
  int nflag = 0;
  for (int t = 0; t < n; ++t) {
    int c0 = bcell(sx[3 * t], 0), c1 = bcell(sx[3 * t + 1], 1), c2 = bcell(sx[3 * t + 2], 2);
    if (c0 < 2 || c1 < 2 || c2 < 2 || c0 >= M[0] - 2 || c1 >= M[1] - 2 || c2 >= M[2] - 2) { ++nflag; continue; }
    bool v = false;
    for (int dz = -2; dz <= 2 && !v; ++dz)
      for (int dy = -2; dy <= 2 && !v; ++dy)
        for (int dx = -2; dx <= 2 && !v; ++dx) v = bcnt[(size_t(c2 + dz) * M[1] + (c1 + dy)) * M[0] + (c0 + dx)] > 0;
    nflag += v;
  }
  printf("boundary particles %d, fluid particles near a wall %.3f, flagged by the engine's near flags %.3f\n", nbd,
         double(nnear) / n, double(nflag) / n);
  auto model = [&](const std::vector<int>& sched, const char* name) {
    double cost = 0, work = 0, flat = 0, hwork = 0, body = 0, pre = 0, lmax = 0, adv = 0, bcost = 0, bwork = 0, bhits = 0, bwalks = 0;
    for (int w0 = 0; w0 < n; w0 += 32) {
      int m = std::min(32, n - w0);
      double tot_max = 0;
      for (int r = 0; r < 25; ++r) {
        int mx = 0;
        uint64_t any = 0;
        int hm = 0;  // a distance pretest per row: the body as often as the row's busiest lane
        for (int l = 0; l < m; ++l) {
          hm = std::max(hm, rowh[size_t(sched[w0 + l]) * 25 + r]);
          mx = std::max(mx, rowc[size_t(sched[w0 + l]) * 25 + r]);
          any |= rowm[size_t(sched[w0 + l]) * 25 + r];
        }
        cost += mx;
        body += __builtin_popcountll(any);
        pre += hm;
      }
      for (int l = 0; l < m; ++l) {
        int tc = 0;
        for (int r = 0; r < 25; ++r) { tc += rowc[size_t(sched[w0 + l]) * 25 + r]; hwork += rowh[size_t(sched[w0 + l]) * 25 + r]; }
        work += tc;
        tot_max = std::max(tot_max, double(tc));
      }
      flat += tot_max;
      int hmax = 0;  // a compact list: the warp runs the body as often as its busiest lane has neighbours
      for (int l = 0; l < m; ++l) {
        int hc = 0;
        for (int r = 0; r < 25; ++r) hc += rowh[size_t(sched[w0 + l]) * 25 + r];
        hmax = std::max(hmax, hc);
      }
      lmax += hmax;
      // A list of candidate ordinals read in one loop over a lane's neighbours, which
      // advances the lane's row (an inner loop) until the row holds its next neighbour:
      // the warp runs the inner loop as often as its furthest-advancing lane per outer
      // iteration.
      {
        int cur[32] = {0}, left[32];
        for (int l = 0; l < m; ++l) left[l] = rowh[size_t(sched[w0 + l]) * 25 + 0];
        for (int t = 0; t < hmax; ++t) {
          int amax = 0;
          for (int l = 0; l < m; ++l) {
            int a = 0;
            while (cur[l] < 25 && left[l] == 0) {
              ++cur[l];
              ++a;
              if (cur[l] < 25) left[l] = rowh[size_t(sched[w0 + l]) * 25 + cur[l]];
            }
            if (cur[l] < 25) --left[l];
            amax = std::max(amax, a);
          }
          adv += amax;
        }
      }
      bool any = false;
      for (int l = 0; l < m; ++l) any |= bnear[sched[w0 + l]] != 0;
      if (any) {
        bwalks += 1;
        for (int r = 0; r < 9; ++r) {
          int mx = 0;
          for (int l = 0; l < m; ++l) {
            int v = bnear[sched[w0 + l]] ? browc[size_t(sched[w0 + l]) * 9 + r] : 0;
            mx = std::max(mx, v);
            bwork += v;
            bhits += bnear[sched[w0 + l]] ? browh[size_t(sched[w0 + l]) * 9 + r] : 0;
          }
          bcost += mx;
        }
      }
    }
    printf("%-16s fluid: iterations %.4g active %.2f flat %.2f hits/iter %.2f body runs %.4g at %.2f (row pretest: %.4g at %.2f; list: %.4g at %.2f; ordinal list row advances %.4g) | walls: warps walking %.3f iterations %.4g active %.2f hits/iter %.2f | both: active %.2f\n",
           name, cost, work / cost, work / flat, hwork / cost, body, hwork / std::max(body, 1.0), pre, hwork / std::max(pre, 1.0), lmax,
           hwork / std::max(lmax, 1.0), adv, bwalks / ((n + 31) / 32), bcost, bwork / std::max(bcost, 1.0),
           bhits / std::max(bcost, 1.0), (work + bwork) / (cost + bcost));
  };
  printf("n %d  avg neighbours %.2f\n", n, std::accumulate(nb.begin(), nb.end(), 0.0) / n);
  std::vector<int> hist(12, 0);
  for (int v : nb) hist[std::min(v / 5, 11)]++;
  for (int k = 0; k < 12; ++k) printf("nbrs %d-%d: %.3f\n", 5 * k, 5 * k + 4, double(hist[k]) / n);
  std::vector<int> fw(n);
  std::iota(fw.begin(), fw.end(), 0);
  model(fw, "forward");
  for (int thr : {8, 12, 16, 20, 24, 28, 32}) {
    std::vector<int> g;
    for (int t = 0; t < n; ++t) if (nb[t] >= thr) g.push_back(t);
    for (int t = 0; t < n; ++t) if (nb[t] < thr) g.push_back(t);
    char nm[64]; snprintf(nm, 64, "group %d", thr);
    model(g, nm);
  }
  { // 3 groups
    for (auto pr : std::vector<std::pair<int,int>>{{24, 12}, {28, 16}, {20, 10}}) {
      std::vector<int> g;
      for (int t = 0; t < n; ++t) if (nb[t] >= pr.first) g.push_back(t);
      for (int t = 0; t < n; ++t) if (nb[t] < pr.first && nb[t] >= pr.second) g.push_back(t);
      for (int t = 0; t < n; ++t) if (nb[t] < pr.second) g.push_back(t);
      char nm[64]; snprintf(nm, 64, "3 groups %d/%d", pr.first, pr.second);
      model(g, nm);
    }
  }
  {
    std::vector<int> g;
    for (int t = 0; t < n; ++t) if (bnear[t]) g.push_back(t);
    for (int t = 0; t < n; ++t) if (!bnear[t]) g.push_back(t);
    model(g, "walls first");
    std::vector<int> g2;
    for (int t = 0; t < n; ++t) if (!bnear[t]) g2.push_back(t);
    for (int t = 0; t < n; ++t) if (bnear[t]) g2.push_back(t);
    model(g2, "walls last");
    for (int thr : {16, 24}) {
      std::vector<int> g3;
      for (int t = 0; t < n; ++t) if (bnear[t]) g3.push_back(t);
      for (int t = 0; t < n; ++t) if (!bnear[t] && nb[t] >= thr) g3.push_back(t);
      for (int t = 0; t < n; ++t) if (!bnear[t] && nb[t] < thr) g3.push_back(t);
      char nm[64]; snprintf(nm, 64, "walls, then %d", thr);
      model(g3, nm);
    }
  }
  { // full sort by neighbour count, stable
    std::vector<int> g(n);
    std::iota(g.begin(), g.end(), 0);
    std::stable_sort(g.begin(), g.end(), [&](int a, int b) { return nb[a] > nb[b]; });
    model(g, "sorted by count");
  }
}
