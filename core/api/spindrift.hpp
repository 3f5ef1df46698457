// Header-only C++ wrapper of the C API (spindrift.h): RAII world handle, exceptions
// instead of status codes (thrown on the host's side of the boundary only), std::vector
// readouts. Same thread-safety rules as the C API.
//
//   spindrift::World w = spindrift::World::from_file("scene.toml");
//   w.set_camera(cam);
//   int steps = w.advance(1.0 / 60);
//   spindrift::Particles p = w.particles();
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "spindrift.h"

namespace spindrift {

class Error : public std::runtime_error {
 public:
  Error(spd_status s, const std::string& msg) : std::runtime_error(msg), m_status(s) {}
  spd_status status() const { return m_status; }

 private:
  spd_status m_status;
};

inline void check(spd_status s) {
  if (s != SPD_OK) throw Error(s, std::string(spd_status_name(s)) + ": " + spd_last_error());
}

struct Particles {
  std::vector<float> position, velocity;  // 3 per particle
  std::vector<int8_t> level;
  std::vector<int64_t> id;
  size_t size() const { return id.size(); }
};

class World {
 public:
  static World from_string(const std::string& toml, const std::string& name = "<string>",
                           const spd_create_options* opt = nullptr) {
    spd_world* w = nullptr;
    check(spd_world_create_from_string(toml.c_str(), name.c_str(), opt, &w));
    return World(w);
  }
  static World from_file(const std::string& path, const spd_create_options* opt = nullptr) {
    spd_world* w = nullptr;
    check(spd_world_create_from_file(path.c_str(), opt, &w));
    return World(w);
  }

  World(World&& o) noexcept : m_w(std::exchange(o.m_w, nullptr)) {}
  World& operator=(World&& o) noexcept {
    if (this != &o) {
      spd_world_destroy(m_w);
      m_w = std::exchange(o.m_w, nullptr);
    }
    return *this;
  }
  World(const World&) = delete;
  World& operator=(const World&) = delete;
  ~World() { spd_world_destroy(m_w); }

  spd_world* handle() const { return m_w; }

  void step() { check(spd_world_step(m_w)); }
  // Returns the number of internal steps taken; alpha (optional) the leftover fraction.
  int advance(double frame_time, double* alpha = nullptr) {
    int32_t n = 0;
    check(spd_world_advance(m_w, frame_time, &n, alpha));
    return n;
  }
  double time() const {
    double t = 0;
    check(spd_world_time(m_w, &t, nullptr));
    return t;
  }
  int64_t steps() const {
    int64_t s = 0;
    check(spd_world_time(m_w, nullptr, &s));
    return s;
  }
  spd_stats stats() const {
    spd_stats s{};
    check(spd_world_stats(m_w, &s));
    return s;
  }

  void set_param(const std::string& key, const std::string& toml_value) {
    check(spd_world_set_param(m_w, key.c_str(), toml_value.c_str()));
  }
  std::string get_param(const std::string& key) const {
    size_t need = 0;
    check(spd_world_get_param(m_w, key.c_str(), nullptr, 0, &need));  // the size query
    std::string v(need, '\0');
    check(spd_world_get_param(m_w, key.c_str(), v.data(), v.size(), &need));
    v.resize(need ? need - 1 : 0);
    return v;
  }

  void set_camera(const spd_camera& c) { check(spd_world_set_camera(m_w, &c)); }
  spd_camera camera() const {
    spd_camera c{};
    check(spd_world_get_camera(m_w, &c));
    return c;
  }
  void clear_camera() { check(spd_world_clear_camera(m_w)); }

  Particles particles() const {
    Particles p;
    int64_t n = 0;
    check(spd_world_particle_count(m_w, &n));
    for (;;) {  // the count cannot change between the calls (no step in between), but be safe
      p.position.resize(3 * size_t(n));
      p.velocity.resize(3 * size_t(n));
      p.level.resize(size_t(n));
      p.id.resize(size_t(n));
      int64_t got = 0;
      spd_status s = spd_world_read_particles(m_w, p.position.data(), p.velocity.data(), p.level.data(), p.id.data(),
                                              n, &got);
      if (s == SPD_ERR_BUFFER_TOO_SMALL) {
        n = got;
        continue;
      }
      check(s);
      return p;
    }
  }
  spd_device_pointers device_pointers() const {
    spd_device_pointers d{};
    check(spd_world_device_pointers(m_w, &d));
    return d;
  }

 private:
  explicit World(spd_world* w) : m_w(w) {}
  spd_world* m_w = nullptr;
};

}  // namespace spindrift
