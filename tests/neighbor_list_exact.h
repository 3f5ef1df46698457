// The neighbour list (performance.neighbor_list) on a mixed-scale state, exactly, on a
// given backend: a split-and-merge state from 60 CPU steps (fine particles next to
// coarse ones) is restored into worlds that make no split/merge decision (so no merge
// atomics and the fused forces-and-integration pass on every step), with the list off
// and on, at "auto" lanes and at one lane with the heavy particles on 16; after 30 steps
// positions, velocities and densities are the same bit for bit, list on or off.
// Shared by test_physics (CPU) and test_gpu_parity (CUDA). Needs SPINDRIFT_SOURCE_DIR.
#pragma once
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/config/scene.h"
#include "core/sim/world.h"
#include "tests/same_bits.h"
#include "core/strategy/registry.h"
#include "strategies/builtin.h"

inline void expect_neighbor_list_exact_on_mixed_scale_state(sph::Backend backend) {
  using namespace sph;
  register_builtin_strategies(StrategyRegistry::global());
  const std::string path = std::string(SPINDRIFT_SOURCE_DIR) + "/scenes/paper/split_merge.toml";
  const std::vector<std::string> small = {"resolution.target_count=4000", "adaptivity.decide_interval=1",
                                          "strategies.split.type=\"surface_only\""};
  WorldState state;
  {
    auto w = World::create(load_scene(path, small), Backend::Cpu);
    for (int k = 0; k < 60; ++k) w->step();
    ASSERT_GT(w->stats().per_level[1], 0);
    state = w->save_state();
  }
  struct Lanes {
    const char* lanes;
    int heavy;
  };
  for (Lanes L : {Lanes{"\"auto\"", 0}, Lanes{"1", 16}}) {
    SCOPED_TRACE(std::string("lanes ") + L.lanes + ", heavy lanes " + std::to_string(L.heavy));
    FrameSnapshot f[2];
    for (int list = 0; list < 2; ++list) {
      std::vector<std::string> sets = small;
      sets.push_back("adaptivity.decide_interval=1000000");
      sets.push_back(std::string("performance.lanes_per_particle=") + L.lanes);
      sets.push_back("performance.heavy_lanes=" + std::to_string(L.heavy));
      sets.push_back(std::string("performance.neighbor_list=") + (list ? "64" : "0"));
      auto w = World::create(load_scene(path, sets), backend);
      w->restore_state(state);
      for (int k = 0; k < 30; ++k) w->step();
      f[list] = w->snapshot();
    }
    ASSERT_EQ(f[0].count(), f[1].count());
    ASSERT_GT(f[0].count(), 0u);
    EXPECT_EQ(f[0].id, f[1].id);
    EXPECT_TRUE(same_bits(f[0].position, f[1].position));
    EXPECT_TRUE(same_bits(f[0].velocity, f[1].velocity));
    EXPECT_TRUE(same_bits(f[0].density, f[1].density));
    int fine = 0;
    for (int8_t l : f[0].level) fine += l == 1;
    EXPECT_GT(fine, 0);
  }
}
