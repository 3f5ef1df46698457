// Where the CPU models (bench/warp_model, bench/adaptive_model) keep a scene's state after
// STEPS steps between calls: $WARP_MODEL_DIR (default /tmp)/<tool>_<scene>_<STEPS>_<sets>.bin,
// each --set KEY=VALUE with its characters other than letters, digits and '.' made '_'.
#pragma once
#include <cctype>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/config/scene.h"

inline std::string model_state_path(const char* tool, const sph::SceneConfig& sc, int steps,
                                    const std::vector<std::string>& sets) {
  const char* dir = std::getenv("WARP_MODEL_DIR");
  std::string path = std::string(dir ? dir : "/tmp") + "/" + tool + "_" + sc.name + "_" + std::to_string(steps);
  for (std::string k : sets) {
    for (char& c : k)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.') c = '_';
    path += "_" + k;
  }
  return path + ".bin";
}
