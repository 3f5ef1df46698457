// A parameter tree with source locations (Mitsuba-style properties): every value
// remembers file:line:col, every read is recorded, and finish() rejects any key that
// nobody read, suggesting the closest valid name. toml++ stays out of this header
// (it does not compile under nvcc); parsing lives in params.cpp.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace sph {

struct SourceLoc {
  std::string file;
  int line = 0;
  int column = 0;
  std::string str() const;  // "file:line:col" (or "file" when line is 0)
};

class ParamNode;
using ParamTable = std::map<std::string, std::shared_ptr<ParamNode>>;
using ParamArray = std::vector<std::shared_ptr<ParamNode>>;

// One value in the tree: bool, integer, float, string, array or table.
class ParamNode {
 public:
  using Value = std::variant<std::monostate, bool, int64_t, double, std::string, ParamArray, ParamTable>;
  Value value;
  SourceLoc loc;
  mutable bool used = false;

  bool is_table() const { return std::holds_alternative<ParamTable>(value); }
  bool is_array() const { return std::holds_alternative<ParamArray>(value); }
  const char* type_name() const;  // "boolean", "integer", "float", "string", "array", "table"
};

// A view of one table in the tree, with the dotted path that leads to it ("physics",
// "fluid[0]"). Getters mark keys as read and throw ConfigError with file:line:key on a
// wrong type or range. Integers are accepted where floats are expected.
class Params {
 public:
  Params() = default;
  Params(std::shared_ptr<ParamNode> table, std::string path, std::string file);

  const std::string& path() const { return m_path; }
  const std::string& file() const { return m_file; }
  SourceLoc loc() const;
  SourceLoc loc(const std::string& key) const;  // location of a key (table's if missing)
  std::string key_path(const std::string& key) const;  // "physics.rho0"

  bool has(const std::string& key) const;
  bool is_string(const std::string& key) const;  // present and a string
  std::vector<std::string> keys() const;

  double get_double(const std::string& key, std::optional<double> def = std::nullopt) const;
  // Range-checked: min/max inclusive unless the *_open flags say otherwise.
  double get_double_in(const std::string& key, std::optional<double> def, double min, double max,
                       bool min_open = false, bool max_open = false) const;
  int64_t get_int(const std::string& key, std::optional<int64_t> def = std::nullopt) const;
  int64_t get_int_in(const std::string& key, std::optional<int64_t> def, int64_t min, int64_t max) const;
  bool get_bool(const std::string& key, std::optional<bool> def = std::nullopt) const;
  std::string get_string(const std::string& key, std::optional<std::string> def = std::nullopt) const;
  // One of a fixed set of choices; the error lists them.
  std::string get_enum(const std::string& key, const std::vector<std::string>& choices,
                       std::optional<std::string> def = std::nullopt) const;
  // Fixed-size numeric array, e.g. [x, y, z].
  std::vector<double> get_vec(const std::string& key, size_t n,
                              std::optional<std::vector<double>> def = std::nullopt) const;
  std::vector<std::string> get_string_list(const std::string& key,
                                           std::optional<std::vector<std::string>> def = std::nullopt) const;

  Params table(const std::string& key) const;           // must exist and be a table
  std::optional<Params> opt_table(const std::string& key) const;
  std::vector<Params> table_array(const std::string& key) const;  // [[key]]; empty if missing

  // Throws ConfigError naming file:line and the full key for every key in this table
  // (recursively) that was never read, with "did you mean 'x'?" from the read/known keys.
  void finish() const;

  // Error helper: "file:line:col: key 'physics.rho0': <msg>".
  [[noreturn]] void fail(const std::string& key, const std::string& msg) const;

  std::shared_ptr<ParamNode> node() const { return m_node; }

 private:
  const ParamNode* find(const std::string& key) const;
  std::shared_ptr<ParamNode> m_node;
  std::string m_path;
  std::string m_file;
};

// Parse TOML text (file name used in messages). Throws ConfigError with file:line:col.
std::shared_ptr<ParamNode> parse_toml(const std::string& text, const std::string& file);
std::shared_ptr<ParamNode> parse_toml_file(const std::string& path);
// Whole file as text; ConfigError "cannot open <what> 'path': <reason>".
std::string read_text_file(const std::string& path, const std::string& what);

// Apply "a.b.c=value" (value in TOML syntax: 1.5, true, "str", [1,2,3]; a bare word is
// taken as a string). Creates missing tables. Errors name the --set argument.
void apply_override(ParamNode& root, const std::string& assignment);

// Write the tree back as TOML (the resolved scene written beside the output).
std::string to_toml(const ParamNode& root);

// Closest of candidates by edit distance, or "" if none is close enough.
std::string closest_name(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace sph
