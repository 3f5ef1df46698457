// Out-of-tree C++ consumer: the RAII wrapper over the installed library.
#include <cstdio>
#include <spindrift.hpp>

int main() {
  try {
    auto w = spindrift::World::from_string(
        "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n[resolution]\nspacing = 0.02\n"
        "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\n[physics]\nsound_speed = 10.0\n");
    int n = w.advance(3.5 * std::stod(w.get_param("time.dt")));
    auto p = w.particles();
    std::printf("consumer_cpp: %d steps, %zu particles\n", n, p.size());
    return n == 3 && p.size() == 125 ? 0 : 1;
  } catch (const spindrift::Error& e) {
    std::fprintf(stderr, "consumer_cpp: %s\n", e.what());
    return 1;
  }
}
