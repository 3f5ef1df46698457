// Strategy registry: string ids to factories, one per backend. Explicit registration
// (register_builtin_strategies in strategies/, plugins later); a duplicate id is an
// error, an unknown id lists the available ones.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/config/params.h"
#include "core/exec/backend.h"
#include "core/strategy/strategy.h"

namespace sph {

enum class StrategyKind { Surface, Split, Blending };
const char* strategy_kind_name(StrategyKind k);  // "surface", "split", "blending"

class StrategyRegistry {
 public:
  template <class I>
  using Factory = std::function<std::unique_ptr<I>(const Params&)>;

  static StrategyRegistry& global();

  void add_surface(const std::string& id, Backend b, Factory<SurfaceDetector> f);
  void add_split(const std::string& id, Backend b, Factory<SplitCriterion> f);
  void add_blending(const std::string& id, Backend b, Factory<BlendingScheme> f);

  // Build from a table with `type = "id"`; the table's other keys are the strategy's own
  // parameters (it must read all of them; unread keys fail in Params::finish()). A table
  // without `type` means default_id (so that `[strategies.split] threshold = 5` tunes the
  // default criterion); with no default_id, `type` is required.
  std::unique_ptr<SurfaceDetector> make_surface(const Params& table, Backend b, const std::string& default_id = {}) const;
  std::unique_ptr<SplitCriterion> make_split(const Params& table, Backend b, const std::string& default_id = {}) const;
  std::unique_ptr<BlendingScheme> make_blending(const Params& table, Backend b, const std::string& default_id = {}) const;

  std::vector<std::string> ids(StrategyKind k) const;
  bool has(StrategyKind k, const std::string& id, Backend b) const;

 private:
  template <class I>
  using Table = std::map<std::string, std::map<Backend, Factory<I>>>;
  Table<SurfaceDetector> m_surface;
  Table<SplitCriterion> m_split;
  Table<BlendingScheme> m_blending;
};

}  // namespace sph
