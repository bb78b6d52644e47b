#pragma once
// One typed description of every parameter a model, policy, oracle or run accepts (DESIGN.md
// section 4b, in the spirit of OpenSpiel's GameParameter): name, type, default, range or
// choices, help. It is the only place defaults and ranges are written: registries fill
// defaults and validate from it, the CLI generates its options and help from it, constructors
// check their typed structs against it, and summaries record the canonical text of every value.
//
// Components are named by spec strings, `name` or `name(key=value, ...)`; a list value is
// written in brackets or as the comma-separated tail of its key (`lambda=[0.3,0.3]` and
// `lambda=0.3,0.3` are the same), a string may be quoted. `name:ARG` is short for the
// component's positional parameter (`priority:2,1` = `priority(order=[2,1])`).

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "stablerl/core/params.hpp"

namespace stablerl {

/// The type of a parameter's value.
enum class ParamType {
  kInt,         ///< signed 64-bit integer
  kUInt,        ///< unsigned 64-bit integer (seeds, counts)
  kDouble,      ///< finite double
  kDoubleList,  ///< comma-separated finite doubles
  kIntList,     ///< comma-separated integers
  kString,      ///< free text (a file name, a policy spec)
  kBool,        ///< true or false
  kChoice,      ///< one of a fixed list of words
};

/// A typed value; the alternative matches the ParamType (kChoice holds a string).
using ParamValue = std::variant<std::int64_t, std::uint64_t, double, std::vector<double>,
                                std::vector<std::int64_t>, std::string, bool>;

/// Maps a parameter name to the spelling errors use ("C" -> "--C" on the command line).
using FieldNamer = std::function<std::string(std::string_view)>;

/// One parameter: its type, default, admissible values and help.
class ParamDef {
 public:
  ParamDef(std::string name, ParamType type);

  // Builders, chained: ParamDef("gamma", ParamType::kDouble).def(0.9).open_range(0, 1).doc(...).
  /// The default, as the canonical text of a value (validated when the schema is used).
  ParamDef& def(std::string text);
  ParamDef& def(double x);
  ParamDef& def(std::int64_t x);
  ParamDef& def(const std::vector<double>& xs);
  ParamDef& def(bool b);
  /// No default: the value may be left out and the component derives it (the help says how).
  ParamDef& derived();
  /// Numbers and list entries lie in [lo, hi], with either end open.
  ParamDef& range(double lo, double hi, bool lo_open = false, bool hi_open = false);
  /// Shorthand for range(lo, hi, true, true).
  ParamDef& open_range(double lo, double hi) { return range(lo, hi, true, true); }
  /// At least x (x excluded when open).
  ParamDef& at_least(double x, bool open = false);
  /// The admissible words of a kChoice.
  ParamDef& choices(std::vector<std::string> words);
  /// Lists: at least n entries.
  ParamDef& min_size(std::size_t n);
  /// List entries (or a kDouble) must be integers, e.g. queue lengths.
  ParamDef& integral();
  ParamDef& doc(std::string help);
  /// A kString that names a policy (a nested spec) unless it is one of `keywords`: the policy
  /// registry resolves a given value against the same model with the rest of the parameters,
  /// so that a bad nested spec is refused before anything runs, naming this parameter. With
  /// `may_plan` false the nested policy must not plan (draw no samples per decision).
  ParamDef& policy_spec(std::vector<std::string> keywords = {}, bool may_plan = true);

  const std::string& name() const { return name_; }
  ParamType type() const { return type_; }
  const std::string& help() const { return help_; }
  /// The default's canonical text; nullopt for a derived parameter.
  const std::optional<std::string>& default_text() const { return default_; }
  bool is_derived() const { return !default_.has_value(); }
  const std::vector<std::string>& choice_words() const { return choices_; }
  /// Whether the value is a nested policy spec (policy_spec()).
  bool names_policy() const { return names_policy_; }
  /// The words such a parameter accepts besides a policy spec.
  const std::vector<std::string>& policy_keywords() const { return policy_keywords_; }
  /// Whether the nested policy may plan.
  bool policy_may_plan() const { return policy_may_plan_; }

  /// Parses and validates text; errors name `field`.
  ParamValue parse(std::string_view text, std::string_view field) const;
  /// Validates a typed value (what constructors call on their structs); errors name `field`,
  /// list entries as field[k] (1-based).
  void check(const ParamValue& value, std::string_view field) const;
  void check(double x) const { check(ParamValue{x}, name_); }
  void check(const std::vector<double>& xs) const { check(ParamValue{xs}, name_); }
  void check(std::int64_t x) const { check(ParamValue{x}, name_); }
  /// The canonical text of a value, which parse() reads back to the same value.
  std::string format(const ParamValue& value) const;
  /// What is allowed, in words ("an integer >= 1", "a number in (0, 1)").
  std::string allowed() const;
  /// A short type tag for help texts: INT, UINT, NUMBER, LIST, INTS, TEXT, BOOL, a|b|c.
  std::string type_name() const;
  /// Same type and admissible set (defaults may differ): one validator can serve both.
  bool same_contract(const ParamDef& other) const;

 private:
  void check_number(double x, std::string_view field, const std::string& shown) const;

  std::string name_;
  ParamType type_;
  std::optional<std::string> default_;
  double lo_ = -std::numeric_limits<double>::infinity();
  double hi_ = std::numeric_limits<double>::infinity();
  bool lo_open_ = false, hi_open_ = false;
  std::vector<std::string> choices_;
  std::size_t min_size_ = 0;
  bool integral_ = false;
  bool names_policy_ = false, policy_may_plan_ = true;
  std::vector<std::string> policy_keywords_;
  std::string help_;
};

/// Values resolved against a schema: every parameter with a default or a given value, typed.
class Params {
 public:
  bool has(std::string_view name) const;
  std::int64_t integer(std::string_view name) const;
  std::uint64_t count(std::string_view name) const;
  double real(std::string_view name) const;
  const std::vector<double>& list(std::string_view name) const;
  const std::vector<std::int64_t>& int_list(std::string_view name) const;
  /// kString and kChoice values.
  const std::string& text(std::string_view name) const;
  bool flag(std::string_view name) const;
  /// list(name), or `fallback` when the parameter was left to be derived.
  std::vector<double> list_or(std::string_view name, std::vector<double> fallback) const;
  /// The canonical text of every value held, defaults included.
  const ParamMap& texts() const { return texts_; }

  void set(const std::string& name, ParamValue value, std::string text);

 private:
  const ParamValue& at(std::string_view name) const;
  std::map<std::string, ParamValue, std::less<>> values_;
  ParamMap texts_;
};

/// The parameters of one component.
class ParamSchema {
 public:
  ParamSchema() = default;
  ParamSchema(std::initializer_list<ParamDef> defs);

  /// Appends a parameter; throws if the name is taken.
  ParamSchema& add(ParamDef def);
  /// Appends every parameter of `other` (names must be new).
  ParamSchema& extend(const ParamSchema& other);
  const ParamDef* find(std::string_view name) const;
  /// The parameter `name`; throws if there is none (a programming error).
  const ParamDef& operator[](std::string_view name) const;
  const std::vector<ParamDef>& defs() const { return defs_; }
  std::vector<std::string> names() const;

  /// Defaults filled in, every given value parsed and validated. An unknown name throws
  /// naming `owner` ("model two_queue") and listing the known ones. Errors use namer(name)
  /// as the field when a namer is given.
  Params resolve(const ParamMap& given, std::string_view owner, const FieldNamer& namer = {}) const;

 private:
  std::vector<ParamDef> defs_;
};

/// A component named by a spec string: its registry name and the parameters it sets.
struct ComponentSpec {
  std::string name;
  ParamMap params;
  /// Text after "name:" (the positional short form), empty if none.
  std::string positional;
};

/// Parses `name`, `name:ARG` or `name(key=value, ...)`; errors name `field`.
ComponentSpec parse_component_spec(std::string_view text, std::string_view field);
/// `name(key=value,...)` with lists in brackets and strings quoted where needed; `name` when no
/// parameter is set. parse_component_spec reads it back to the same spec.
std::string format_component_spec(const std::string& name, const ParamMap& params);

/// `arg` as one shell word for display (quoted when it holds anything but plain characters);
/// commands are recorded this way, never executed through a shell.
std::string quote_argument(std::string_view arg);

/// "--" + name with '_' spelled '-': how the CLI spells a parameter ("H_max" -> "--H-max").
std::string flag_name(std::string_view name);

/// A table of named entries (models, policies, oracles), in registration order. Registration is
/// explicit, never through static initialisers, which a static library can silently drop.
template <class Entry>
class NamedTable {
 public:
  explicit NamedTable(std::string kind) : kind_(std::move(kind)) {}
  /// Adds an entry; throws if its name is taken.
  void add(Entry entry);
  /// The entry `name`; throws stablerl::Error naming the kind and listing every name.
  const Entry& entry(std::string_view name) const;
  const Entry* find(std::string_view name) const;
  std::vector<std::string> names() const;
  const std::vector<Entry>& entries() const { return entries_; }
  const std::string& kind() const { return kind_; }

 private:
  std::string kind_;
  std::vector<Entry> entries_;
};

/// Throws stablerl::Error(kind, name, "one of ...") for an unknown name.
[[noreturn]] void throw_unknown_name(const std::string& kind, std::string_view name,
                                     const std::vector<std::string>& names);

/// Throws stablerl::Error: `name` is registered twice.
[[noreturn]] void throw_duplicate_name(const std::string& kind, std::string_view name);

template <class Entry>
void NamedTable<Entry>::add(Entry entry) {
  if (find(entry.name)) throw_duplicate_name(kind_, entry.name);
  entries_.push_back(std::move(entry));
}

template <class Entry>
const Entry* NamedTable<Entry>::find(std::string_view name) const {
  for (const auto& e : entries_) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

template <class Entry>
const Entry& NamedTable<Entry>::entry(std::string_view name) const {
  if (const Entry* e = find(name)) return *e;
  throw_unknown_name(kind_, name, names());
}

template <class Entry>
std::vector<std::string> NamedTable<Entry>::names() const {
  std::vector<std::string> out;
  out.reserve(entries_.size());
  for (const auto& e : entries_) out.push_back(e.name);
  return out;
}

}  // namespace stablerl
