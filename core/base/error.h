// Error types. Every user-facing failure is one of these, caught in apps/ and turned
// into an exit code: ConfigError -> 2 (bad input), SimulationError -> 3, DeviceError -> 3.
#pragma once
#include <stdexcept>
#include <string>

namespace sph {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct SimulationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct DeviceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace sph
