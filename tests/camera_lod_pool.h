// The scene of the camera_lod plugin's tests (test_plugins on the CPU, test_plugins_gpu
// on both backends), with the [strategies.split] table's body and any extra tables.
#pragma once
#include <string>

namespace spindrift_test {

// A shallow pool 0.8 m long seen from beyond its x = 0 end: the camera eye is 0.2 m
// outside the tank, so particles within split_distance = 0.45 m of it are x < ~0.25.
inline std::string pool_scene(const std::string& split_table, const std::string& extra = "") {
  return R"(
[domain]
min = [0.0, 0.0, 0.0]
max = [0.8, 0.3, 0.2]
[resolution]
spacing = 0.025
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.8, 0.1, 0.2]
[physics]
sound_speed = 20.0
viscosity = 0.01
artificial_viscosity = 0.05
[adaptivity]
enabled = true
[camera]
eye = [-0.2, 0.05, 0.1]
target = [0.4, 0.05, 0.1]
[strategies.split]
)" + split_table + "\n" + extra;
}

}  // namespace spindrift_test
