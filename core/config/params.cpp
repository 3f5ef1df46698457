// Parameter tree: TOML parsing (toml++), typed getters that record every read,
// finish() for unread keys, --set overrides and TOML output.
//
// Keys that were asked for but are absent (left at their default) are remembered in a
// registry beside the tree, so that finish() can suggest "rho0" for a misspelt "rho00"
// even when "rho0" itself is not in the file. It lives outside the tree because
// ParamNode has no room for it and inserting placeholder nodes would show up in
// every walk of node() (and mutate a std::map during reads). Entries hold a weak_ptr:
// a dead table's entry is ignored, so address reuse cannot leak names.
#include "core/config/params.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include <toml++/toml.h>

#include "core/base/error.h"

namespace sph {

namespace {

// A default-constructed node holds nothing; no parser produces one, so treat it as absent.
bool is_empty_node(const ParamNode* n) { return n && std::holds_alternative<std::monostate>(n->value); }

struct KnownKeys {
  std::weak_ptr<const ParamNode> owner;
  std::set<std::string> names;
};
std::mutex g_known_mutex;
std::unordered_map<const ParamNode*, KnownKeys> g_known;
size_t g_known_prune_at = 256;

void remember_key(const std::shared_ptr<ParamNode>& table, const std::string& key) {
  if (!table || !table->is_table()) return;
  std::lock_guard<std::mutex> lock(g_known_mutex);
  KnownKeys& e = g_known[table.get()];
  if (e.owner.expired()) {
    e.owner = table;
    e.names.clear();
  }
  e.names.insert(key);
  if (g_known.size() >= g_known_prune_at) {
    std::erase_if(g_known, [](const auto& kv) { return kv.second.owner.expired(); });
    g_known_prune_at = std::max<size_t>(256, 2 * g_known.size());
  }
}

std::vector<std::string> known_keys(const ParamNode* table) {
  std::lock_guard<std::mutex> lock(g_known_mutex);
  auto it = g_known.find(table);
  if (it == g_known.end() || it->second.owner.expired()) return {};
  return {it->second.names.begin(), it->second.names.end()};
}

// Shortest text that reads back as the same double (also used in messages, where
// "0.1" reads better than "0.10000000000000001").
std::string num_str(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string article(const std::string& word) {
  return (!word.empty() && std::strchr("aeiou", word[0])) ? "an " + word : "a " + word;
}

std::string quote_list(const std::vector<std::string>& items) {
  std::string s;
  for (size_t i = 0; i < items.size(); ++i) s += (i ? ", '" : "'") + items[i] + "'";
  return s;
}

// --- toml++ -> ParamNode -----------------------------------------------------------

SourceLoc to_loc(const toml::source_region& r, const std::string& file) {
  return SourceLoc{file, static_cast<int>(r.begin.line), static_cast<int>(r.begin.column)};
}

std::shared_ptr<ParamNode> convert(const toml::node& n, const SourceLoc& loc, const std::string& file,
                                   const std::string& path);

std::shared_ptr<ParamNode> convert_table(const toml::table& t, const SourceLoc& loc, const std::string& file,
                                         const std::string& path) {
  auto out = std::make_shared<ParamNode>();
  out->loc = loc;
  ParamTable table;
  for (auto&& [k, v] : t) {
    std::string key(k.str());
    // The key's position is where a reader looks for it (a [header] or "key = ...").
    table[key] = convert(v, to_loc(k.source(), file), file, path.empty() ? key : path + "." + key);
  }
  out->value = std::move(table);
  return out;
}

std::shared_ptr<ParamNode> convert(const toml::node& n, const SourceLoc& loc, const std::string& file,
                                   const std::string& path) {
  auto out = std::make_shared<ParamNode>();
  out->loc = loc;
  switch (n.type()) {
    case toml::node_type::table:
      return convert_table(*n.as_table(), loc, file, path);
    case toml::node_type::array: {
      ParamArray arr;
      size_t i = 0;
      for (const toml::node& e : *n.as_array()) {
        arr.push_back(convert(e, to_loc(e.source(), file), file, path + "[" + std::to_string(i) + "]"));
        ++i;
      }
      out->value = std::move(arr);
      break;
    }
    case toml::node_type::string: out->value = std::string(n.as_string()->get()); break;
    case toml::node_type::integer: out->value = static_cast<int64_t>(n.as_integer()->get()); break;
    case toml::node_type::floating_point: out->value = n.as_floating_point()->get(); break;
    case toml::node_type::boolean: out->value = n.as_boolean()->get(); break;
    default:
      // No getter could read a date or time, so refuse it here with its position.
      throw ConfigError(loc.str() + ": key '" + path +
                        "': TOML dates and times are not supported; write the value as a string");
  }
  return out;
}

// --- TOML output --------------------------------------------------------------------

bool is_bare_key(const std::string& k) {
  if (k.empty()) return false;
  for (unsigned char c : k)
    if (!(std::isalnum(c) || c == '_' || c == '-')) return false;
  return true;
}

std::string escape_string(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\t': out += "\\t"; break;
      case '\n': out += "\\n"; break;
      case '\f': out += "\\f"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

std::string key_str(const std::string& k) { return is_bare_key(k) ? k : escape_string(k); }

std::string float_str(double v) {
  std::string s = num_str(v);
  // "1" would read back as an integer.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

bool is_table_array(const ParamNode& n) {
  const auto* arr = std::get_if<ParamArray>(&n.value);
  if (!arr || arr->empty()) return false;
  for (const auto& e : *arr)
    if (!e || !e->is_table()) return false;
  return true;
}

// Children in file order (overrides, which have no line, last).
std::vector<std::pair<std::string, const ParamNode*>> ordered(const ParamTable& t) {
  std::vector<std::pair<std::string, const ParamNode*>> out;
  for (const auto& [k, v] : t)
    if (v && !is_empty_node(v.get())) out.emplace_back(k, v.get());
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    auto key = [](const ParamNode* n) {
      return std::make_tuple(n->loc.line == 0, n->loc.line, n->loc.column);
    };
    return key(a.second) < key(b.second);
  });
  return out;
}

std::string inline_value(const ParamNode& n) {
  return std::visit(
      [&](const auto& v) -> std::string {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::monostate>) {
          return "\"\"";  // unreachable: empty nodes are filtered out before
        } else if constexpr (std::is_same_v<T, bool>) {
          return v ? "true" : "false";
        } else if constexpr (std::is_same_v<T, int64_t>) {
          return std::to_string(v);
        } else if constexpr (std::is_same_v<T, double>) {
          return float_str(v);
        } else if constexpr (std::is_same_v<T, std::string>) {
          return escape_string(v);
        } else if constexpr (std::is_same_v<T, ParamArray>) {
          std::string s = "[";
          bool first = true;
          for (const auto& e : v) {
            if (!e || is_empty_node(e.get())) continue;
            s += (first ? "" : ", ") + inline_value(*e);
            first = false;
          }
          return s + "]";
        } else {
          std::string s = "{";
          bool first = true;
          for (const auto& [k, c] : ordered(v)) {
            s += (first ? " " : ", ") + key_str(k) + " = " + inline_value(*c);
            first = false;
          }
          return s + (first ? "}" : " }");
        }
      },
      n.value);
}

void write_table(std::ostringstream& os, const ParamTable& t, const std::string& header_path) {
  auto children = ordered(t);
  // Plain keys must come before any [sub] header, or TOML would file them under it.
  for (const auto& [k, c] : children)
    if (!c->is_table() && !is_table_array(*c)) os << key_str(k) << " = " << inline_value(*c) << "\n";
  for (const auto& [k, c] : children) {
    std::string p = header_path.empty() ? key_str(k) : header_path + "." + key_str(k);
    if (c->is_table()) {
      os << "\n[" << p << "]\n";
      write_table(os, std::get<ParamTable>(c->value), p);
    } else if (is_table_array(*c)) {
      for (const auto& e : std::get<ParamArray>(c->value)) {
        os << "\n[[" << p << "]]\n";
        write_table(os, std::get<ParamTable>(e->value), p);
      }
    }
  }
}

// --- finish() -----------------------------------------------------------------------

struct Unused {
  SourceLoc loc;
  std::string path;
  std::string suggestion;
};

void collect_unused(const ParamNode& node, const std::string& path, std::vector<Unused>& out) {
  if (const auto* t = std::get_if<ParamTable>(&node.value)) {
    std::vector<std::string> read = known_keys(&node);
    for (const auto& [k, c] : *t)
      if (c && c->used) read.push_back(k);
    for (const auto& [k, c] : *t) {
      if (!c || is_empty_node(c.get())) continue;
      std::string p = path.empty() ? k : path + "." + k;
      if (!c->used) {
        std::vector<std::string> others;
        for (const auto& r : read)
          if (r != k) others.push_back(r);
        out.push_back({c->loc, p, closest_name(k, others)});
      } else {
        collect_unused(*c, p, out);
      }
    }
  } else if (const auto* a = std::get_if<ParamArray>(&node.value)) {
    for (size_t i = 0; i < a->size(); ++i) {
      const auto& c = (*a)[i];
      if (!c || is_empty_node(c.get())) continue;
      std::string p = path + "[" + std::to_string(i) + "]";
      if (!c->used)
        out.push_back({c->loc, p, ""});
      else
        collect_unused(*c, p, out);
    }
  }
}

// --- --set --------------------------------------------------------------------------

std::string trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  size_t e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

// A word the shell user obviously meant as text (--set strategies.neighbors=grid).
bool is_bare_word(const std::string& s) {
  if (s.empty()) return false;
  for (unsigned char c : s)
    if (std::isspace(c) || std::strchr("\"'[]{}=,#", c)) return false;
  return true;
}

void set_loc_recursive(ParamNode& n, const SourceLoc& loc) {
  n.loc = loc;
  if (auto* t = std::get_if<ParamTable>(&n.value))
    for (auto& [k, c] : *t) set_loc_recursive(*c, loc);
  if (auto* a = std::get_if<ParamArray>(&n.value))
    for (auto& c : *a) set_loc_recursive(*c, loc);
}

// "fluid[1]" -> ("fluid", 1); "physics" -> ("physics", -1); malformed -> ("", -1).
std::pair<std::string, long> split_index(const std::string& part) {
  size_t lb = part.find('[');
  if (lb == std::string::npos) return {part, -1};
  if (part.back() != ']' || lb == 0 || lb + 2 >= part.size()) return {"", -1};
  std::string digits = part.substr(lb + 1, part.size() - lb - 2);
  long idx = 0;
  auto res = std::from_chars(digits.data(), digits.data() + digits.size(), idx);
  if (res.ec != std::errc() || res.ptr != digits.data() + digits.size() || idx < 0) return {"", -1};
  return {part.substr(0, lb), idx};
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

size_t levenshtein(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

}  // namespace

// --- SourceLoc / ParamNode ------------------------------------------------------------

std::string SourceLoc::str() const {
  if (line <= 0) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

const char* ParamNode::type_name() const {
  switch (value.index()) {
    case 1: return "boolean";
    case 2: return "integer";
    case 3: return "float";
    case 4: return "string";
    case 5: return "array";
    case 6: return "table";
    default: return "nothing";
  }
}

// --- Params -------------------------------------------------------------------------

Params::Params(std::shared_ptr<ParamNode> table, std::string path, std::string file)
    : m_node(std::move(table)), m_path(std::move(path)), m_file(std::move(file)) {}

SourceLoc Params::loc() const {
  if (m_node) return m_node->loc;
  return SourceLoc{m_file, 0, 0};
}

SourceLoc Params::loc(const std::string& key) const {
  const ParamNode* n = find(key);
  return n ? n->loc : loc();
}

std::string Params::key_path(const std::string& key) const {
  if (key.empty()) return m_path;
  return m_path.empty() ? key : m_path + "." + key;
}

const ParamNode* Params::find(const std::string& key) const {
  if (!m_node) return nullptr;
  auto* t = std::get_if<ParamTable>(&m_node->value);
  if (!t) return nullptr;
  auto it = t->find(key);
  if (it == t->end() || !it->second || is_empty_node(it->second.get())) return nullptr;
  return it->second.get();
}

// Asking whether a key is there makes it a known key of the table, so that a misspelt
// optional key gets "did you mean" from finish() like one read with a getter.
bool Params::has(const std::string& key) const {
  remember_key(m_node, key);
  return find(key) != nullptr;
}
bool Params::is_string(const std::string& key) const {
  remember_key(m_node, key);
  const ParamNode* n = find(key);
  return n && std::holds_alternative<std::string>(n->value);
}

std::vector<std::string> Params::keys() const {
  std::vector<std::string> out;
  if (!m_node) return out;
  if (auto* t = std::get_if<ParamTable>(&m_node->value))
    for (const auto& [k, v] : *t)
      if (v && !is_empty_node(v.get())) out.push_back(k);
  return out;
}

void Params::fail(const std::string& key, const std::string& msg) const {
  std::string what = key.empty() ? (m_path.empty() ? std::string() : "table '" + m_path + "': ")
                                 : "key '" + key_path(key) + "': ";
  throw ConfigError(loc(key).str() + ": " + what + msg);
}

namespace {

// Free helpers rather than members: params.h stays as the owner wrote it.
[[noreturn]] void fail_required(const Params& p, const std::string& key, const std::string& what) {
  // At the table that lacks it (its file:line:column where the file gives one).
  throw ConfigError(p.loc().str() + ": key '" + p.key_path(key) + "' is required (" + what + ")");
}

std::string range_text(const std::string& lo, const std::string& hi, bool has_lo, bool has_hi, bool min_open,
                       bool max_open) {
  if (has_lo && has_hi)
    return std::string(min_open ? "(" : "[") + lo + ", " + hi + (max_open ? ")" : "]");
  if (has_lo) return std::string("must be ") + (min_open ? "> " : ">= ") + lo;
  if (has_hi) return std::string("must be ") + (max_open ? "< " : "<= ") + hi;
  return "any value";
}

}  // namespace

double Params::get_double(const std::string& key, std::optional<double> def) const {
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "a number");
  }
  n->used = true;
  if (auto* d = std::get_if<double>(&n->value)) return *d;
  if (auto* i = std::get_if<int64_t>(&n->value)) return static_cast<double>(*i);
  fail(key, std::string("expected a float, got ") + n->type_name());
}

double Params::get_double_in(const std::string& key, std::optional<double> def, double min, double max,
                             bool min_open, bool max_open) const {
  bool present = has(key);
  double v = get_double(key, def);
  if (!present) return v;
  // Written so that NaN fails every bound.
  bool ok = (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  if (!ok) {
    bool has_lo = std::isfinite(min), has_hi = std::isfinite(max);
    std::string r = range_text(num_str(min), num_str(max), has_lo, has_hi, min_open, max_open);
    if (has_lo && has_hi)
      fail(key, num_str(v) + " is out of range " + r);
    fail(key, num_str(v) + " is out of range (" + r + ")");
  }
  return v;
}

int64_t Params::get_int(const std::string& key, std::optional<int64_t> def) const {
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "an integer");
  }
  n->used = true;
  if (auto* i = std::get_if<int64_t>(&n->value)) return *i;
  fail(key, std::string("expected an integer, got ") + n->type_name());
}

int64_t Params::get_int_in(const std::string& key, std::optional<int64_t> def, int64_t min, int64_t max) const {
  bool present = has(key);
  int64_t v = get_int(key, def);
  if (present && (v < min || v > max)) {
    bool has_lo = min != std::numeric_limits<int64_t>::min();
    bool has_hi = max != std::numeric_limits<int64_t>::max();
    std::string r = range_text(std::to_string(min), std::to_string(max), has_lo, has_hi, false, false);
    if (has_lo && has_hi) fail(key, std::to_string(v) + " is out of range " + r);
    fail(key, std::to_string(v) + " is out of range (" + r + ")");
  }
  return v;
}

bool Params::get_bool(const std::string& key, std::optional<bool> def) const {
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "true or false");
  }
  n->used = true;
  if (auto* b = std::get_if<bool>(&n->value)) return *b;
  fail(key, std::string("expected a boolean, got ") + n->type_name());
}

std::string Params::get_string(const std::string& key, std::optional<std::string> def) const {
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "a string");
  }
  n->used = true;
  if (auto* s = std::get_if<std::string>(&n->value)) return *s;
  fail(key, std::string("expected a string, got ") + n->type_name());
}

std::string Params::get_enum(const std::string& key, const std::vector<std::string>& choices,
                             std::optional<std::string> def) const {
  if (!has(key)) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "one of " + quote_list(choices));
  }
  std::string v = get_string(key);
  if (std::find(choices.begin(), choices.end(), v) != choices.end()) return v;
  std::string msg = "'" + v + "' is not one of " + quote_list(choices);
  std::string near = closest_name(v, choices);
  if (!near.empty()) msg += " (did you mean '" + near + "'?)";
  fail(key, msg);
}

std::vector<double> Params::get_vec(const std::string& key, size_t n,
                                    std::optional<std::vector<double>> def) const {
  const ParamNode* node = find(key);
  std::string shape = n == 3 ? "a [x, y, z] array" : "an array of " + std::to_string(n) + " numbers";
  if (!node) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, shape);
  }
  node->used = true;
  const auto* arr = std::get_if<ParamArray>(&node->value);
  if (!arr) fail(key, "expected " + shape + ", got " + node->type_name());
  if (arr->size() != n)
    fail(key, "expected " + shape + ", got " + std::to_string(arr->size()) + " element" +
                  (arr->size() == 1 ? "" : "s"));
  std::vector<double> out;
  for (size_t i = 0; i < n; ++i) {
    const ParamNode& e = *(*arr)[i];
    e.used = true;
    if (auto* d = std::get_if<double>(&e.value)) {
      if (!std::isfinite(*d))
        fail(key, "element " + std::to_string(i) + " is " + num_str(*d) + ", expected a finite number");
      out.push_back(*d);
    } else if (auto* iv = std::get_if<int64_t>(&e.value)) {
      out.push_back(static_cast<double>(*iv));
    } else {
      fail(key, "element " + std::to_string(i) + " is " + article(e.type_name()) + ", expected a number");
    }
  }
  return out;
}

std::vector<std::string> Params::get_string_list(const std::string& key,
                                                 std::optional<std::vector<std::string>> def) const {
  const ParamNode* node = find(key);
  if (!node) {
    remember_key(m_node, key);
    if (def) return *def;
    fail_required(*this, key, "an array of strings");
  }
  node->used = true;
  const auto* arr = std::get_if<ParamArray>(&node->value);
  if (!arr) fail(key, std::string("expected an array of strings, got ") + node->type_name());
  std::vector<std::string> out;
  for (size_t i = 0; i < arr->size(); ++i) {
    const ParamNode& e = *(*arr)[i];
    e.used = true;
    const auto* s = std::get_if<std::string>(&e.value);
    if (!s) fail(key, "element " + std::to_string(i) + " is " + article(e.type_name()) + ", expected a string");
    out.push_back(*s);
  }
  return out;
}

Params Params::table(const std::string& key) const {
  auto t = opt_table(key);
  if (!t) fail_required(*this, key, "a table [" + key_path(key) + "]");
  return *t;
}

std::optional<Params> Params::opt_table(const std::string& key) const {
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    return std::nullopt;
  }
  n->used = true;
  if (!n->is_table()) fail(key, std::string("expected a table, got ") + n->type_name());
  // find() hands out a const view; the Params needs the owning pointer.
  auto sp = std::get<ParamTable>(m_node->value).at(key);
  return Params(sp, key_path(key), m_file);
}

std::vector<Params> Params::table_array(const std::string& key) const {
  std::vector<Params> out;
  const ParamNode* n = find(key);
  if (!n) {
    remember_key(m_node, key);
    return out;
  }
  n->used = true;
  const auto* arr = std::get_if<ParamArray>(&n->value);
  if (!arr) {
    std::string hint = n->is_table() ? " (write [[" + key_path(key) + "]], not [" + key_path(key) + "])" : "";
    fail(key, std::string("expected an array of tables, got ") + n->type_name() + hint);
  }
  for (size_t i = 0; i < arr->size(); ++i) {
    const auto& e = (*arr)[i];
    if (!e->is_table())
      fail(key, "element " + std::to_string(i) + " is " + article(e->type_name()) + ", expected a table");
    e->used = true;
    out.emplace_back(e, key_path(key) + "[" + std::to_string(i) + "]", m_file);
  }
  return out;
}

void Params::finish() const {
  if (!m_node) return;
  std::vector<Unused> unused;
  collect_unused(*m_node, m_path, unused);
  if (unused.empty()) return;
  std::stable_sort(unused.begin(), unused.end(), [](const Unused& a, const Unused& b) {
    return std::make_tuple(a.loc.line == 0, a.loc.line, a.loc.column) <
           std::make_tuple(b.loc.line == 0, b.loc.line, b.loc.column);
  });
  auto line = [](const Unused& u) {
    std::string s = u.loc.str() + ": unknown key '" + u.path + "'";
    if (!u.suggestion.empty()) s += " (did you mean '" + u.suggestion + "'?)";
    return s;
  };
  if (unused.size() == 1)
    throw ConfigError(line(unused[0]) + "; no part of the engine reads it");
  std::string msg = std::to_string(unused.size()) + " unknown keys; no part of the engine reads them:";
  for (const auto& u : unused) msg += "\n  " + line(u);
  throw ConfigError(msg);
}

// --- parsing --------------------------------------------------------------------------

// toml++ 3.3.0 (Debian 12) reaches TOML_UNREACHABLE, undefined behaviour, in its
// non-ASCII whitespace test when a non-ASCII character stands where whitespace may
// (between tokens), e.g. `name = "x" é` (found by fuzz/fuzz_scene.cpp; reproducer in
// fuzz/findings/). TOML 1.0 allows non-ASCII only inside strings and comments, so text
// with a non-ASCII byte anywhere else is refused here, with its place, before the
// library sees it. Strings and comments are followed with the TOML 1.0 lexical rules,
// conservatively: a quote opens a string only where TOML allows one (after = [ , { . or
// at the start of a line, spaces aside), so malformed text such as `0"""é` (a second
// fuzz finding) is refused here rather than read differently by the library.
void reject_non_ascii_outside_strings(const std::string& text, const std::string& file, bool value_only = false) {
  int line = 1, col = 1;
  const size_t n = text.size();
  size_t i = 0;
  auto starts = [&](const char* tok) { return text.compare(i, std::strlen(tok), tok) == 0; };
  auto advance = [&](size_t k) {
    for (size_t e = std::min(n, i + k); i < e; ++i) {
      if (text[i] == '\n') ++line, col = 1;
      else if ((static_cast<unsigned char>(text[i]) & 0xC0) != 0x80) ++col;
    }
  };
  // toml++ 3.3.0 also reaches TOML_UNREACHABLE when, inside a basic string, a backslash
  // is followed (whitespace and newlines aside) by a non-ASCII character: it asks whether
  // that character is whitespace that a line-ending backslash trims (third and fourth
  // fuzz findings, fuzz/findings/toml_unreachable_backslash_*.bin). `\` directly before a
  // non-ASCII character is no valid escape; a line-ending backslash whose next line
  // starts with one is valid TOML that this library version cannot read safely. Both are
  // refused here, with their place and what to write instead.
  auto check_escape = [&]() {
    size_t j = i + 1;
    while (j < n && (text[j] == ' ' || text[j] == '\t')) ++j;
    if (j < n && static_cast<unsigned char>(text[j]) >= 0x80)
      throw ConfigError(file + ":" + std::to_string(line) + ":" + std::to_string(col) +
                        ": a backslash followed by a non-ASCII character is not a valid escape in a TOML "
                        "string; write the character without the backslash, or \\\\ for a backslash");
    while (j < n && (text[j] == ' ' || text[j] == '\t' || text[j] == '\r' || text[j] == '\n')) ++j;
    if (j < n && static_cast<unsigned char>(text[j]) >= 0x80)
      throw ConfigError(file + ":" + std::to_string(line) + ":" + std::to_string(col) +
                        ": a line-ending backslash in a multi-line string followed by a line that starts with a "
                        "non-ASCII character cannot be read safely by the TOML library (toml++ 3.3); put an "
                        "ASCII character first on that line or remove the backslash");
  };
  // Where a quote may open a string depends on the side of '=' (fifth fuzz finding:
  // `0."x` is a number followed by junk, not a dotted key with a quoted part). Contexts:
  // T top level, H table header, A array (values only), I inline table.
  std::vector<char> ctx{'T'};
  bool key_side = !value_only;  // in T or I: before the '='
  char prev = '\n';  // the last character outside strings and comments that is not a space
  while (i < n) {
    const char c = text[i];
    const char top = ctx.back();
    const bool keyish = top == 'H' || ((top == 'T' || top == 'I') && key_side);
    const bool opens = keyish ? (prev == '\n' || prev == '.' || prev == '{' || prev == ',' || prev == '[')
                              : (prev == '=' || prev == '[' || prev == ',' || prev == '\n');
    if (c == '#') {
      while (i < n && text[i] != '\n') advance(1);
    } else if (opens && !keyish && (starts("\"\"\"") || starts("'''"))) {
      const char* close = c == '"' ? "\"\"\"" : "'''";
      advance(3);
      while (i < n && !starts(close)) {
        const bool escape = c == '"' && text[i] == '\\';
        if (escape) check_escape();
        advance(escape ? 2 : 1);
      }
      advance(3);
      prev = '"';
    } else if (opens && (c == '"' || c == '\'')) {
      advance(1);
      while (i < n && text[i] != c && text[i] != '\n') {
        const bool escape = c == '"' && text[i] == '\\';
        if (escape) check_escape();
        advance(escape ? 2 : 1);
      }
      advance(1);
      prev = '"';
    } else if (static_cast<unsigned char>(c) >= 0x80) {
      throw ConfigError(file + ":" + std::to_string(line) + ":" + std::to_string(col) +
                        ": non-ASCII character outside a string or comment; TOML allows it only inside quotes "
                        "or after #");
    } else {
      switch (c) {
        case '\n':
          if (top == 'T') key_side = true;
          break;
        case '=':
          if (top == 'T' || top == 'I') key_side = false;
          break;
        case '[':
          ctx.push_back((top == 'T' && key_side) || top == 'H' ? 'H' : 'A');
          break;
        case '{':
          ctx.push_back('I');
          key_side = true;
          break;
        case ']':
        case '}':
          if (ctx.size() > 1) ctx.pop_back();
          key_side = top == 'H' && ctx.back() == 'T';  // after a header, a new key; after a value, none
          break;
        case ',':
          if (top == 'I') key_side = true;
          break;
        default:
          break;
      }
      if (c != ' ' && c != '\t' && c != '\r') prev = c;
      advance(1);
    }
  }
}

std::shared_ptr<ParamNode> parse_toml(const std::string& text, const std::string& file) {
  reject_non_ascii_outside_strings(text, file);
  try {
    toml::table t = toml::parse(std::string_view(text), std::string_view(file));
    return convert_table(t, SourceLoc{file, 0, 0}, file, "");
  } catch (const toml::parse_error& e) {
    SourceLoc loc = to_loc(e.source(), file);
    throw ConfigError(loc.str() + ": TOML syntax error: " + std::string(e.description()));
  }
}

std::string read_text_file(const std::string& path, const std::string& what) {
  // stdio rather than ifstream: errno then tells why (ENOENT, EACCES, EISDIR).
  errno = 0;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw ConfigError("cannot open " + what + " '" + path + "': " + std::strerror(errno));
  std::string text;
  char buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) text.append(buf, n);
  bool bad = std::ferror(f);
  int err = errno;
  std::fclose(f);
  // A directory opens fine and only fails on read (EISDIR).
  if (bad) throw ConfigError("cannot open " + what + " '" + path + "': " + std::strerror(err));
  return text;
}

std::shared_ptr<ParamNode> parse_toml_file(const std::string& path) {
  return parse_toml(read_text_file(path, "TOML file"), path);
}

// --- overrides ------------------------------------------------------------------------

void apply_override(ParamNode& root, const std::string& assignment) {
  auto bad = [&](const std::string& why) -> ConfigError {
    return ConfigError("--set '" + assignment + "': " + why);
  };
  size_t eq = assignment.find('=');
  if (eq == std::string::npos) throw bad("expected key.path=value");
  std::string key = trim(assignment.substr(0, eq));
  std::string text = trim(assignment.substr(eq + 1));
  if (key.empty()) throw bad("the key before '=' is empty");
  if (text.empty()) throw bad("the value after '=' is empty (write \"\" for an empty string)");

  std::vector<std::string> parts;
  for (size_t b = 0;;) {
    size_t d = key.find('.', b);
    std::string part = trim(key.substr(b, d == std::string::npos ? std::string::npos : d - b));
    if (part.empty()) throw bad("empty component in key '" + key + "'");
    parts.push_back(part);
    if (d == std::string::npos) break;
    b = d + 1;
  }

  SourceLoc loc{"--set " + assignment, 0, 0};
  std::shared_ptr<ParamNode> value;
  try {
    reject_non_ascii_outside_strings(text, "--set '" + assignment + "'", true);
    toml::table t = toml::parse("v = " + text, std::string_view("--set"));
    if (t.size() != 1 || !t.contains("v")) throw bad("the value must be a single TOML value");
    const toml::node& v = *t.get("v");
    if (v.is_date() || v.is_time() || v.is_date_time()) {
      value = std::make_shared<ParamNode>();
      value->value = text;
    } else {
      value = convert(v, loc, loc.file, key);
    }
  } catch (const toml::parse_error& e) {
    if (!is_bare_word(text)) throw bad("the value is not valid TOML: " + std::string(e.description()));
    value = std::make_shared<ParamNode>();
    value->value = text;
  }
  set_loc_recursive(*value, loc);

  ParamNode* cur = &root;
  std::string walked;
  for (size_t i = 0; i < parts.size(); ++i) {
    auto [name, index] = split_index(parts[i]);
    if (name.empty()) throw bad("malformed key component '" + parts[i] + "'");
    if (!is_bare_key(name)) throw bad("'" + name + "' is not a key (use letters, digits, '_' and '-')");
    bool last = i + 1 == parts.size();
    auto* table = std::get_if<ParamTable>(&cur->value);
    if (!table) throw bad("'" + walked + "' is " + article(cur->type_name()) + ", not a table");
    walked += (walked.empty() ? "" : ".") + parts[i];
    auto it = table->find(name);
    bool absent = it == table->end() || !it->second || is_empty_node(it->second.get());

    if (index >= 0) {
      if (absent) throw bad("'" + name + "' does not exist, so it has no element " + std::to_string(index));
      auto* arr = std::get_if<ParamArray>(&it->second->value);
      if (!arr) throw bad("'" + name + "' is " + article(it->second->type_name()) + ", not an array");
      if (static_cast<size_t>(index) >= arr->size())
        throw bad("'" + name + "' has " + std::to_string(arr->size()) + " elements, no index " +
                  std::to_string(index));
      if (last) {
        (*arr)[index] = value;
        return;
      }
      cur = (*arr)[index].get();
      continue;
    }
    if (last) {
      if (!absent && it->second->is_table() && !value->is_table())
        throw bad("'" + walked + "' is a table; set one of its keys instead");
      (*table)[name] = value;
      return;
    }
    if (absent) {
      auto t = std::make_shared<ParamNode>();
      t->value = ParamTable{};
      t->loc = loc;
      (*table)[name] = t;
      cur = t.get();
    } else {
      cur = it->second.get();
    }
  }
}

// --- output / names -------------------------------------------------------------------

std::string to_toml(const ParamNode& root) {
  std::ostringstream os;
  if (const auto* t = std::get_if<ParamTable>(&root.value)) {
    write_table(os, *t, "");
  } else if (!is_empty_node(&root)) {
    // A lone value has no key in TOML; give it one so the text still parses.
    os << "value = " << inline_value(root) << "\n";
  }
  std::string s = os.str();
  if (!s.empty() && s[0] == '\n') s.erase(0, 1);
  return s;
}

std::string closest_name(const std::string& word, const std::vector<std::string>& candidates) {
  size_t limit = std::max<size_t>(2, word.size() / 3);
  std::string best;
  size_t best_d = std::numeric_limits<size_t>::max();
  const std::string w = lower(word);
  for (const auto& c : candidates) {
    // Case-folded, so that "b" still finds "B".
    size_t d = levenshtein(w, lower(c));
    // Replacing every letter is no "typo": "xy" should not suggest "dt".
    if (d > limit || d >= std::max(word.size(), c.size())) continue;
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best;
}

}  // namespace sph
