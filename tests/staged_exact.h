// The staged density pass (performance.staged_search, core/neighbors/staged.h) against
// the global-memory search, exactly, on a given backend: a single-scale dam break of
// about 100k particles (rows of 46 particles, so that a tile of 256 spans six rows and
// most tiles' windows fit, but the tiles across a z layer of the column do not) runs 30
// steps with the staged search off and on, with the neighbour list off and on; the
// positions, velocities and densities must be the same bit for bit, and the staged run
// must have staged tiles and searched others globally (both paths ran). A third run with
// staged_capacity = 1024 (fewer windows fit: more tiles fall back on the capacity checks)
// must give the same state too. Shared by
// test_physics (CPU) and test_gpu_parity (CUDA). Needs SPINDRIFT_SOURCE_DIR.
#pragma once
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/sim/world.h"
#include "tests/same_bits.h"

inline void expect_staged_search_exact(sph::Backend backend, int steps = 30) {
  using namespace sph;
  const std::string path = std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/paper/high_res.toml";
  for (const char* list : {"0", "64"}) {
    SCOPED_TRACE(std::string("neighbor_list ") + list);
    FrameSnapshot f[3];
    World::StagedCounts tiles[3];
    for (int staged = 0; staged < 3; ++staged) {
      std::vector<std::string> sets = {"resolution.target_count=100000", "performance.lanes_per_particle=1",
                                       std::string("performance.neighbor_list=") + list,
                                       std::string("performance.staged_search=") + (staged ? "true" : "false")};
      if (staged == 2) sets.push_back("performance.staged_capacity=1024");
      auto w = World::create(load_scene(path, sets), backend);
      for (int k = 0; k < steps; ++k) w->step();
      f[staged] = w->snapshot();
      tiles[staged] = w->staged_counts();
    }
    EXPECT_EQ(tiles[0].staged + tiles[0].searched, 0);  // off: the staged pass never ran
    EXPECT_GT(tiles[1].staged, tiles[1].searched);      // most tiles staged ...
    EXPECT_GT(tiles[1].searched, 0);                    // ... and some searched globally
    EXPECT_GT(tiles[2].searched, tiles[1].searched);    // a smaller window: more fall back
    ASSERT_EQ(f[0].count(), f[1].count());
    ASSERT_EQ(f[0].count(), f[2].count());
    ASSERT_GT(f[0].count(), 90000u);
    EXPECT_EQ(f[0].id, f[1].id);
    EXPECT_TRUE(same_bits(f[0].position, f[1].position));
    EXPECT_TRUE(same_bits(f[0].velocity, f[1].velocity));
    EXPECT_TRUE(same_bits(f[0].density, f[1].density));
    EXPECT_TRUE(same_bits(f[0].position, f[2].position));
    EXPECT_TRUE(same_bits(f[0].density, f[2].density));
    // The fluid has moved: the comparison is not of an untouched initial state.
    float vmax = 0.f;
    for (float v : f[1].velocity) vmax = std::max(vmax, std::abs(v));
    EXPECT_GT(vmax, 0.1f);
  }
}
