#include "stablerl/core/param_spec.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

ParamDef::ParamDef(std::string name, ParamType type) : name_(std::move(name)), type_(type) {
  if (type_ == ParamType::kBool) default_ = "false";
}

ParamDef& ParamDef::def(std::string text) {
  default_ = std::move(text);
  return *this;
}
ParamDef& ParamDef::def(double x) {
  return def(format_double(x));
}
ParamDef& ParamDef::def(std::int64_t x) {
  return def(std::to_string(x));
}
ParamDef& ParamDef::def(const std::vector<double>& xs) {
  return def(format_double_list(xs));
}
ParamDef& ParamDef::def(bool b) {
  return def(std::string(b ? "true" : "false"));
}
ParamDef& ParamDef::derived() {
  default_.reset();
  return *this;
}
ParamDef& ParamDef::range(double lo, double hi, bool lo_open, bool hi_open) {
  lo_ = lo;
  hi_ = hi;
  lo_open_ = lo_open;
  hi_open_ = hi_open;
  return *this;
}
ParamDef& ParamDef::at_least(double x, bool open) {
  return range(x, std::numeric_limits<double>::infinity(), open, false);
}
ParamDef& ParamDef::choices(std::vector<std::string> words) {
  choices_ = std::move(words);
  return *this;
}
ParamDef& ParamDef::min_size(std::size_t n) {
  min_size_ = n;
  return *this;
}
ParamDef& ParamDef::integral() {
  integral_ = true;
  return *this;
}
ParamDef& ParamDef::policy_spec(std::vector<std::string> keywords, bool may_plan) {
  names_policy_ = true;
  policy_keywords_ = std::move(keywords);
  policy_may_plan_ = may_plan;
  return *this;
}
ParamDef& ParamDef::doc(std::string help) {
  help_ = std::move(help);
  return *this;
}

namespace {

bool is_int_type(ParamType t) {
  return t == ParamType::kInt || t == ParamType::kUInt || t == ParamType::kIntList;
}

std::string bound_text(double x) {
  return format_double(x);
}

std::string range_suffix(double lo, double hi, bool lo_open, bool hi_open) {
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && has_hi) {
    return fmt::format(" in {}{}, {}{}", lo_open ? '(' : '[', bound_text(lo), bound_text(hi),
                       hi_open ? ')' : ']');
  }
  if (has_lo) return fmt::format(" {} {}", lo_open ? ">" : ">=", bound_text(lo));
  if (has_hi) return fmt::format(" {} {}", hi_open ? "<" : "<=", bound_text(hi));
  return "";
}

std::string words_text(const std::vector<std::string>& words) {
  if (words.size() == 2) return words[0] + " or " + words[1];
  return fmt::format("one of {}", fmt::join(words, ", "));
}

std::uint64_t parse_uint(std::string_view field, std::string_view text) {
  std::string_view t = text;
  while (!t.empty() && (t.front() == ' ' || t.front() == '\t')) t.remove_prefix(1);
  while (!t.empty() && (t.back() == ' ' || t.back() == '\t')) t.remove_suffix(1);
  std::uint64_t x = 0;
  auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), x);
  if (!t.empty() && ec == std::errc() && ptr == t.data() + t.size()) return x;
  // Integral scientific notation (1e6), which users write for step counts.
  double d = 0;
  auto [p2, e2] = std::from_chars(t.data(), t.data() + t.size(), d);
  if (!t.empty() && e2 == std::errc() && p2 == t.data() + t.size() && std::isfinite(d) && d >= 0 &&
      d == std::floor(d) && d < 18446744073709551616.0) {
    return static_cast<std::uint64_t>(d);
  }
  throw Error(std::string(field), std::string(text), "an integer >= 0");
}

}  // namespace

std::string ParamDef::allowed() const {
  const std::string suffix = range_suffix(lo_, hi_, lo_open_, hi_open_);
  const std::string scalar = (integral_ || is_int_type(type_) ? "an integer" : "a number") + suffix;
  switch (type_) {
    case ParamType::kInt:
    case ParamType::kUInt:
    case ParamType::kDouble:
      return scalar;
    case ParamType::kDoubleList:
    case ParamType::kIntList: {
      std::string what = integral_ || type_ == ParamType::kIntList ? "integers" : "numbers";
      std::string out =
          min_size_ > 1 ? fmt::format("a comma-separated list of at least {} {}", min_size_, what)
                        : fmt::format("a comma-separated list of {}", what);
      if (!suffix.empty()) out += ", each" + suffix;
      return out;
    }
    case ParamType::kString:
      return "text";
    case ParamType::kBool:
      return "true or false";
    case ParamType::kChoice:
      return words_text(choices_);
  }
  return "";
}

std::string ParamDef::type_name() const {
  switch (type_) {
    case ParamType::kInt:
      return "INT";
    case ParamType::kUInt:
      return "UINT";
    case ParamType::kDouble:
      return "NUMBER";
    case ParamType::kDoubleList:
      return "LIST";
    case ParamType::kIntList:
      return "INTS";
    case ParamType::kString:
      return "TEXT";
    case ParamType::kBool:
      return "BOOL";
    case ParamType::kChoice:
      return fmt::format("{}", fmt::join(choices_, "|"));
  }
  return "";
}

bool ParamDef::same_contract(const ParamDef& o) const {
  return type_ == o.type_ && lo_ == o.lo_ && hi_ == o.hi_ && lo_open_ == o.lo_open_ &&
         hi_open_ == o.hi_open_ && choices_ == o.choices_ && min_size_ == o.min_size_ &&
         integral_ == o.integral_;
}

void ParamDef::check_number(double x, std::string_view field, const std::string& shown) const {
  const bool ok = std::isfinite(x) && (lo_open_ ? x > lo_ : x >= lo_) &&
                  (hi_open_ ? x < hi_ : x <= hi_) && (!integral_ || x == std::floor(x));
  if (!ok) {
    const std::string suffix = range_suffix(lo_, hi_, lo_open_, hi_open_);
    throw Error(std::string(field), shown,
                (integral_ || is_int_type(type_) ? "an integer" : "a number") + suffix);
  }
}

void ParamDef::check(const ParamValue& v, std::string_view field) const {
  switch (type_) {
    case ParamType::kInt: {
      const auto x = std::get<std::int64_t>(v);
      check_number(static_cast<double>(x), field, std::to_string(x));
      return;
    }
    case ParamType::kUInt: {
      const auto x = std::get<std::uint64_t>(v);
      check_number(static_cast<double>(x), field, std::to_string(x));
      return;
    }
    case ParamType::kDouble: {
      const double x = std::get<double>(v);
      check_number(x, field, format_double(x));
      return;
    }
    case ParamType::kDoubleList:
    case ParamType::kIntList: {
      std::vector<double> xs;
      std::string shown;
      if (type_ == ParamType::kDoubleList) {
        xs = std::get<std::vector<double>>(v);
        shown = format_double_list(xs);
      } else {
        for (std::int64_t x : std::get<std::vector<std::int64_t>>(v)) {
          xs.push_back(static_cast<double>(x));
        }
        shown = format(v);
      }
      if (xs.size() < min_size_) throw Error(std::string(field), shown, allowed());
      for (std::size_t k = 0; k < xs.size(); ++k) {
        check_number(xs[k], fmt::format("{}[{}]", field, k + 1), format_double(xs[k]));
      }
      return;
    }
    case ParamType::kChoice: {
      const auto& s = std::get<std::string>(v);
      for (const auto& w : choices_) {
        if (w == s) return;
      }
      throw Error(std::string(field), s, allowed());
    }
    case ParamType::kString:
    case ParamType::kBool:
      return;
  }
}

ParamValue ParamDef::parse(std::string_view text, std::string_view field) const {
  ParamValue v;
  switch (type_) {
    case ParamType::kInt: {
      // Integers given as 1e6 or 5.0 are fine; 1.5 is not.
      const std::int64_t x = parse_int(field, text);
      v = x;
      break;
    }
    case ParamType::kUInt:
      v = parse_uint(field, text);
      break;
    case ParamType::kDouble:
      v = parse_double(field, text);
      break;
    case ParamType::kDoubleList:
      v = parse_double_list(field, text);
      break;
    case ParamType::kIntList:
      v = parse_int_list(field, text);
      break;
    case ParamType::kString:
      v = std::string(text);
      break;
    case ParamType::kBool:
      if (text == "true" || text == "1") {
        v = true;
      } else if (text == "false" || text == "0") {
        v = false;
      } else {
        throw Error(std::string(field), std::string(text), "true or false");
      }
      break;
    case ParamType::kChoice:
      v = std::string(text);
      break;
  }
  check(v, field);
  return v;
}

std::string ParamDef::format(const ParamValue& v) const {
  switch (type_) {
    case ParamType::kInt:
      return std::to_string(std::get<std::int64_t>(v));
    case ParamType::kUInt:
      return std::to_string(std::get<std::uint64_t>(v));
    case ParamType::kDouble:
      return format_double(std::get<double>(v));
    case ParamType::kDoubleList:
      return format_double_list(std::get<std::vector<double>>(v));
    case ParamType::kIntList:
      return fmt::format("{}", fmt::join(std::get<std::vector<std::int64_t>>(v), ","));
    case ParamType::kString:
    case ParamType::kChoice:
      return std::get<std::string>(v);
    case ParamType::kBool:
      return std::get<bool>(v) ? "true" : "false";
  }
  return "";
}

// Params.

void Params::set(const std::string& name, ParamValue value, std::string text) {
  values_[name] = std::move(value);
  texts_[name] = std::move(text);
}

bool Params::has(std::string_view name) const {
  return values_.find(name) != values_.end();
}

const ParamValue& Params::at(std::string_view name) const {
  auto it = values_.find(name);
  if (it == values_.end()) {
    throw Error(fmt::format("internal: parameter '{}' was read but never resolved", name));
  }
  return it->second;
}

namespace {
template <class T>
const T& get_as(const ParamValue& v, std::string_view name) {
  if (const T* p = std::get_if<T>(&v)) return *p;
  throw Error(fmt::format("internal: parameter '{}' was read with the wrong type", name));
}
}  // namespace

std::int64_t Params::integer(std::string_view name) const {
  return get_as<std::int64_t>(at(name), name);
}
std::uint64_t Params::count(std::string_view name) const {
  return get_as<std::uint64_t>(at(name), name);
}
double Params::real(std::string_view name) const {
  return get_as<double>(at(name), name);
}
const std::vector<double>& Params::list(std::string_view name) const {
  return get_as<std::vector<double>>(at(name), name);
}
const std::vector<std::int64_t>& Params::int_list(std::string_view name) const {
  return get_as<std::vector<std::int64_t>>(at(name), name);
}
const std::string& Params::text(std::string_view name) const {
  return get_as<std::string>(at(name), name);
}
bool Params::flag(std::string_view name) const {
  return get_as<bool>(at(name), name);
}
std::vector<double> Params::list_or(std::string_view name, std::vector<double> fallback) const {
  return has(name) ? list(name) : fallback;
}

// ParamSchema.

ParamSchema::ParamSchema(std::initializer_list<ParamDef> defs) {
  for (const auto& d : defs) add(d);
}

ParamSchema& ParamSchema::add(ParamDef def) {
  if (find(def.name()))
    throw Error(fmt::format("internal: parameter '{}' declared twice", def.name()));
  defs_.push_back(std::move(def));
  return *this;
}

ParamSchema& ParamSchema::extend(const ParamSchema& other) {
  for (const auto& d : other.defs_) add(d);
  return *this;
}

const ParamDef* ParamSchema::find(std::string_view name) const {
  for (const auto& d : defs_) {
    if (d.name() == name) return &d;
  }
  return nullptr;
}

const ParamDef& ParamSchema::operator[](std::string_view name) const {
  if (const ParamDef* d = find(name)) return *d;
  throw Error(fmt::format("internal: no parameter '{}' in this schema", name));
}

std::vector<std::string> ParamSchema::names() const {
  std::vector<std::string> out;
  for (const auto& d : defs_) out.push_back(d.name());
  return out;
}

Params ParamSchema::resolve(const ParamMap& given, std::string_view owner,
                            const FieldNamer& namer) const {
  for (const auto& [key, value] : given) {
    if (!find(key)) {
      throw Error(fmt::format("{} parameter", owner), key,
                  defs_.empty() ? std::string("none (it takes no parameters)")
                                : fmt::format("one of {}", fmt::join(names(), ", ")));
    }
  }
  Params out;
  for (const auto& d : defs_) {
    auto it = given.find(d.name());
    const bool given_here = it != given.end() && !(it->second.empty() && d.is_derived());
    if (!given_here && d.is_derived()) continue;
    const std::string& text = given_here ? it->second : *d.default_text();
    const std::string field = namer ? namer(d.name()) : d.name();
    ParamValue v = d.parse(text, field);
    out.set(d.name(), v, d.format(v));
  }
  return out;
}

// Spec strings.

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool valid_name(std::string_view name) {
  if (name.empty()) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

// Splits at commas outside brackets, parentheses and quotes.
std::vector<std::string> split_top(std::string_view text, std::string_view field,
                                   std::string_view whole) {
  std::vector<std::string> items;
  std::string cur;
  int depth = 0;
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      cur += c;
      if (c == '\\' && i + 1 < text.size()) {
        cur += text[++i];
      } else if (c == '"') {
        quoted = false;
      }
      continue;
    }
    if (c == '"') quoted = true;
    if (c == '[' || c == '(') ++depth;
    if (c == ']' || c == ')') {
      if (--depth < 0) break;
    }
    if (c == ',' && depth == 0) {
      items.push_back(cur);
      cur.clear();
      continue;
    }
    cur += c;
  }
  if (quoted || depth != 0) {
    throw Error(std::string(field), std::string(whole),
                "balanced brackets and quotes, e.g. two_queue(lambda=[0.3,0.3])");
  }
  items.push_back(cur);
  return items;
}

std::string unquote(std::string_view v, std::string_view field, std::string_view whole) {
  if (v.size() >= 2 && v.front() == '"' && v.back() == '"') {
    std::string out;
    for (std::size_t i = 1; i + 1 < v.size(); ++i) {
      if (v[i] == '\\' && i + 2 < v.size()) ++i;
      out += v[i];
    }
    return out;
  }
  if (v.size() >= 2 && v.front() == '[' && v.back() == ']') {
    std::string out;
    for (const auto& item : split_top(v.substr(1, v.size() - 2), field, whole)) {
      if (!out.empty()) out += ',';
      out += std::string(trim(item));
    }
    return out;
  }
  return std::string(v);
}

}  // namespace

ComponentSpec parse_component_spec(std::string_view text, std::string_view field) {
  const std::string_view t = trim(text);
  ComponentSpec spec;
  const auto paren = t.find('(');
  const auto colon = t.find(':');
  const std::string allowed =
      "a name, name:ARG or name(key=value, ...), e.g. sparse-sampling(C=8,H=6)";
  if (paren != std::string_view::npos && (colon == std::string_view::npos || paren < colon)) {
    spec.name = std::string(trim(t.substr(0, paren)));
    if (t.back() != ')' || !valid_name(spec.name)) {
      throw Error(std::string(field), std::string(text), allowed);
    }
    std::string_view inner = trim(t.substr(paren + 1, t.size() - paren - 2));
    if (inner.empty()) return spec;
    std::string last_key;
    bool last_closed = false;  // the last value was bracketed or quoted: it cannot continue
    for (const auto& raw : split_top(inner, field, text)) {
      std::string_view item = trim(raw);
      const auto eq = item.find('=');
      const bool starts_value = !item.empty() && (item.front() == '[' || item.front() == '"');
      if (eq == std::string_view::npos || starts_value) {
        if (last_key.empty() || last_closed || item.empty()) {
          throw Error(std::string(field), std::string(text), allowed);
        }
        spec.params[last_key] += "," + std::string(item);
        continue;
      }
      const std::string key(trim(item.substr(0, eq)));
      const std::string_view value = trim(item.substr(eq + 1));
      if (!valid_name(key) || spec.params.count(key)) {
        throw Error(std::string(field), std::string(text),
                    allowed + (spec.params.count(key) ? " with each key once" : ""));
      }
      spec.params[key] = unquote(value, field, text);
      last_key = key;
      last_closed = !value.empty() && (value.front() == '[' || value.front() == '"');
    }
    return spec;
  }
  if (colon != std::string_view::npos) {
    spec.name = std::string(trim(t.substr(0, colon)));
    spec.positional = std::string(trim(t.substr(colon + 1)));
    if (!valid_name(spec.name) || spec.positional.empty()) {
      throw Error(std::string(field), std::string(text), allowed);
    }
    return spec;
  }
  spec.name = std::string(t);
  if (!valid_name(spec.name)) throw Error(std::string(field), std::string(text), allowed);
  return spec;
}

std::string format_component_spec(const std::string& name, const ParamMap& params) {
  if (params.empty()) return name;
  std::string out = name + "(";
  bool first = true;
  for (const auto& [k, v] : params) {
    if (!first) out += ',';
    first = false;
    out += k + "=";
    const bool plain = !v.empty() && v.find_first_of(",()[]=\" \t\\") == std::string::npos;
    const bool list = !v.empty() && v.find_first_of("()[]=\" \t\\") == std::string::npos;
    if (plain) {
      out += v;
    } else if (list) {
      out += "[" + v + "]";
    } else {
      out += '"';
      for (char c : v) {
        if (c == '"' || c == '\\') out += '\\';
        out += c;
      }
      out += '"';
    }
  }
  return out + ")";
}

std::string quote_argument(std::string_view arg) {
  const bool plain = !arg.empty() && arg.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789-_.,:/=+@%") == std::string_view::npos;
  if (plain) return std::string(arg);
  std::string out = "'";
  for (char c : arg) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string flag_name(std::string_view name) {
  std::string out = "--";
  for (char c : name) out += c == '_' ? '-' : c;
  return out;
}

void throw_unknown_name(const std::string& kind, std::string_view name,
                        const std::vector<std::string>& names) {
  throw Error(kind, std::string(name), fmt::format("one of {}", fmt::join(names, ", ")));
}

void throw_duplicate_name(const std::string& kind, std::string_view name) {
  throw Error(fmt::format("internal: {} '{}' is registered twice", kind, name));
}

}  // namespace stablerl
