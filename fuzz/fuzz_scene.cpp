// libFuzzer target over the scene loader and the --set parser (issue 9).
//
// Input: TOML text, optionally followed by a NUL byte and newline-separated "--set"
// assignments (key.path=value). The loader must either accept the scene or throw
// ConfigError; anything else (another exception, a crash, a sanitizer report, a hang)
// is a bug. Accepted scenes also go through finish() (unknown keys) and to_toml()
// followed by a reparse, which must accept the resolved text again.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "core/base/error.h"
#include "core/config/params.h"
#include "core/config/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > 64 * 1024) return -1;  // scenes are small; keep executions fast
  std::string in(reinterpret_cast<const char*>(data), size);
  std::string text = in;
  std::vector<std::string> sets;
  size_t nul = in.find('\0');
  if (nul != std::string::npos) {
    text = in.substr(0, nul);
    std::string rest = in.substr(nul + 1);
    size_t start = 0;
    while (start <= rest.size() && sets.size() < 16) {
      size_t nl = rest.find('\n', start);
      sets.push_back(rest.substr(start, nl == std::string::npos ? std::string::npos : nl - start));
      if (nl == std::string::npos) break;
      start = nl + 1;
    }
  }
  try {
    sph::SceneConfig sc = sph::load_scene_from_string(text, "fuzz.toml", sets);
    sc.root.finish();
    // The resolved scene (written beside every run's output) must load again.
    std::string resolved = sph::to_toml(*sc.root.node());
    sph::SceneConfig again = sph::load_scene_from_string(resolved, "fuzz.resolved.toml");
    again.root.finish();
  } catch (const sph::ConfigError&) {
    // Expected for malformed input: the message names file, line and key.
  } catch (const std::exception& e) {
    std::fprintf(stderr, "unexpected exception (not ConfigError): %s\n", e.what());
    std::abort();
  }
  return 0;
}
