// Multi-rate time stepping (adaptivity.multi_rate): the check that the second step of a
// pair, which keeps the first step's sort and widens the searches by the skin, finds
// every neighbour of every particle it sums (tests/test_multi_rate.cpp on the CPU,
// tests/test_gpu_parity.cpp on the GPU with its neighbour lists).
#pragma once
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/physics/sph_passes.h"
#include "core/sim/world.h"

namespace sph {

// The paper's split_merge scene, small: splits and merges within a few hundred steps.
inline SceneConfig small_split_merge(const std::string& source_dir, bool multi_rate,
                                     std::vector<std::string> extra = {}) {
  std::vector<std::string> sets = {"resolution.target_count=4000", "adaptivity.decide_interval=10",
                                   std::string("adaptivity.multi_rate=") + (multi_rate ? "true" : "false")};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return load_scene(source_dir + "/scenes/paper/split_merge.toml", sets);
}

// Every pair from step `from` to step `to` whose first step made no decision (nothing
// appended; no particle removed, which only second steps do): each particle summed on the second step (not rate_slow) must have exactly
// the neighbours a brute-force search over the positions it was summed at finds
// (|x_i - x_j| < max(h_i, h_j)); slow particles, not summed, keep their counts.
// Returns the second steps checked.
inline int expect_second_steps_exact(World& w, int64_t from, int64_t to) {
  int checked_steps = 0;
  int64_t fast_checked = 0, level1_checked = 0, mismatched = 0;
  while (w.steps() < from) w.step();
  while (w.steps() < to) {
    EXPECT_EQ(w.steps() % 2, 0);
    const int64_t k = w.scene().adaptivity.decide_interval;
    const bool decides = w.steps() % k == 0 || (w.steps() + 1) % k == 0;
    w.step();  // the first step of a pair
    if (decides) {
      w.step();
      continue;
    }
    const FrameSnapshot before = w.snapshot();
    w.step();  // the second: the positions of `before` are the ones it sums at
    const FrameSnapshot after = w.snapshot();
    // Snapshots leave out removed particles (Lambda 0 in the delete state): those removed
    // by this second step are missing from `after`. A particle removed on the first step
    // would be summed by the second step's search but not by the brute force over `before`,
    // which leaves it out too, so such a particle shows as a mismatch (particles leave on
    // second steps only, IntegratePass).
    std::map<int64_t, size_t> in_after;
    for (size_t j = 0; j < after.count(); ++j) in_after[after.id[j]] = j;
    EXPECT_EQ(in_after.size(), after.count());
    EXPECT_LE(after.count(), before.count()) << "a second step appends nothing";
    const size_t n = before.count();
    for (size_t i = 0; i < n; ++i) {
      const auto it = in_after.find(before.id[i]);
      if (it == in_after.end()) {  // removed by this step: it was blending out
        EXPECT_EQ(before.state[i], kStateDelete) << "particle " << before.id[i] << " vanished";
        continue;
      }
      const size_t ia = it->second;
      if (rate_slow(before.level[i], before.state[i])) {
        EXPECT_EQ(after.neighbors[ia], before.neighbors[i]) << "a slow particle is not summed on a second step";
        continue;
      }
      ++fast_checked;
      level1_checked += before.level[i] == 1;
      int count = 0;
      const float* xi = &before.position[3 * i];
      for (size_t j = 0; j < n; ++j) {
        if (j == i) continue;
        const float* xj = &before.position[3 * j];
        const float dx = xi[0] - xj[0], dy = xi[1] - xj[1], dz = xi[2] - xj[2];
        const float hm = std::max(before.h[i], before.h[j]);
        count += dx * dx + dy * dy + dz * dz < hm * hm;
      }
      if (count != after.neighbors[ia]) {
        ++mismatched;
        ADD_FAILURE() << "step " << w.steps() << ": particle " << before.id[i] << " (level " << int(before.level[i])
                      << ") has " << count << " neighbours, the widened search found " << after.neighbors[ia];
        if (mismatched > 5) return checked_steps;
      }
    }
    ++checked_steps;
  }
  EXPECT_GT(level1_checked, 100 * checked_steps) << "the check needs fine particles";
  std::printf("%d second steps, %lld fast particles checked (%lld fine), %lld mismatched\n", checked_steps,
              (long long)fast_checked, (long long)level1_checked, (long long)mismatched);
  return checked_steps;
}

}  // namespace sph
