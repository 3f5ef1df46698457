#include "core/strategy/registry.h"

#include "core/base/error.h"

namespace sph {

const char* strategy_kind_name(StrategyKind k) {
  switch (k) {
    case StrategyKind::Surface: return "surface";
    case StrategyKind::Split: return "split";
    case StrategyKind::Blending: return "blending";
  }
  return "?";
}

StrategyRegistry& StrategyRegistry::global() {
  static StrategyRegistry r;
  return r;
}

namespace {
template <class T>
void add(T& table, const char* kind, const std::string& id, Backend b, typename T::mapped_type::mapped_type f) {
  auto& per_backend = table[id];
  if (per_backend.count(b))
    throw ConfigError(std::string("strategy id '") + id + "' of kind " + kind + " registered twice for backend " +
                      backend_name(b));
  per_backend[b] = std::move(f);
}

template <class T>
std::string list(const T& table) {
  std::string s;
  for (const auto& [id, _] : table) s += (s.empty() ? "" : ", ") + ("'" + id + "'");
  return s;
}

template <class I, class T>
std::unique_ptr<I> make(const T& table, const char* kind, const Params& p, Backend b, const std::string& def) {
  if (def.empty() && !p.has("type"))
    p.fail("type", "a [strategies." + std::string(kind) + "] table needs `type = \"id\"`, one of " + list(table));
  std::string id = def.empty() ? p.get_string("type") : p.get_string("type", def);
  auto it = table.find(id);
  if (it == table.end()) {
    std::vector<std::string> names;
    for (const auto& [k, _] : table) names.push_back(k);
    std::string near = closest_name(id, names);
    p.fail("type", "unknown " + std::string(kind) + " strategy '" + id + "'" +
                       (near.empty() ? "" : "; did you mean '" + near + "'?") + " Available: " + list(table) +
                       " (a plugin's ids appear once it is loaded: [plugins] load, --plugin-path, "
                       "SPINDRIFT_PLUGIN_PATH)");
  }
  auto f = it->second.find(b);
  if (f == it->second.end())
    p.fail("type", std::string(kind) + " strategy '" + id + "' has no " + backend_name(b) + " implementation");
  return f->second(p);
}
}  // namespace

void StrategyRegistry::add_surface(const std::string& id, Backend b, Factory<SurfaceDetector> f) {
  add(m_surface, "surface", id, b, std::move(f));
}
void StrategyRegistry::add_split(const std::string& id, Backend b, Factory<SplitCriterion> f) {
  add(m_split, "split", id, b, std::move(f));
}
void StrategyRegistry::add_blending(const std::string& id, Backend b, Factory<BlendingScheme> f) {
  add(m_blending, "blending", id, b, std::move(f));
}
std::unique_ptr<SurfaceDetector> StrategyRegistry::make_surface(const Params& p, Backend b, const std::string& def) const {
  return make<SurfaceDetector>(m_surface, "surface", p, b, def);
}
std::unique_ptr<SplitCriterion> StrategyRegistry::make_split(const Params& p, Backend b, const std::string& def) const {
  return make<SplitCriterion>(m_split, "split", p, b, def);
}
std::unique_ptr<BlendingScheme> StrategyRegistry::make_blending(const Params& p, Backend b, const std::string& def) const {
  return make<BlendingScheme>(m_blending, "blending", p, b, def);
}

std::vector<std::string> StrategyRegistry::ids(StrategyKind k) const {
  std::vector<std::string> v;
  auto collect = [&](const auto& t) {
    for (const auto& [id, _] : t) v.push_back(id);
  };
  if (k == StrategyKind::Surface) collect(m_surface);
  if (k == StrategyKind::Split) collect(m_split);
  if (k == StrategyKind::Blending) collect(m_blending);
  return v;
}

bool StrategyRegistry::has(StrategyKind k, const std::string& id, Backend b) const {
  auto check = [&](const auto& t) {
    auto it = t.find(id);
    return it != t.end() && it->second.count(b) > 0;
  };
  if (k == StrategyKind::Surface) return check(m_surface);
  if (k == StrategyKind::Split) return check(m_split);
  return check(m_blending);
}

}  // namespace sph
