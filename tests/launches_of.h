// What `steps` steps of a world submit, by name (the launch tally behind scene_bench
// --launches): shows which path an option took without timing anything (test_physics),
// and that a plugin's launches are counted with the engine's (test_plugins).
#pragma once
#include <map>
#include <string>

#include "core/exec/launch_tally.h"
#include "core/sim/world.h"

namespace spindrift_test {

inline std::map<std::string, int> launches_of(sph::World& w, int steps) {
  static std::map<std::string, int>* seen = nullptr;
  std::map<std::string, int> tally;
  seen = &tally;
  sph::launch_hook() = [](const char* what) { ++(*seen)[what]; };
  try {
    for (int k = 0; k < steps; ++k) w.step();
  } catch (...) {
    sph::launch_hook() = nullptr;
    throw;
  }
  sph::launch_hook() = nullptr;
  return tally;
}

}  // namespace spindrift_test
