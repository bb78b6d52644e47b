#include "settings.hpp"

#include <fmt/format.h>

#include <map>

#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl::detail {
namespace fs = std::filesystem;

std::string where(const fs::path& file, std::int64_t line) {
  return fmt::format("{}:{}", file.string(), line);
}

std::string normalised(std::string key) {
  for (char& c : key) c = c == '-' ? '_' : c;
  return key;
}

std::string value_text(const fs::path& file, const std::string& key, const toml::node& v) {
  if (auto s = v.as_string()) return s->get();
  if (auto i = v.as_integer()) return std::to_string(i->get());
  if (auto f = v.as_floating_point()) return format_double(f->get());
  if (auto b = v.as_boolean()) return b->get() ? "true" : "false";
  if (auto arr = v.as_array()) {
    std::string out;
    for (std::size_t k = 0; k < arr->size(); ++k) {
      const toml::node& item = *arr->get(k);
      if (item.is_array() || item.is_table()) break;
      if (k) out += ',';
      out += value_text(file, key, item);
      if (k + 1 == arr->size()) return out;
    }
  }
  throw Error(
      fmt::format("{}: key '{}' has a value of an unsupported type (allowed: string, "
                  "number, boolean, or an array of them)",
                  where(file, v.source().begin.line), key));
}

namespace {

// `set`: model parameters as "key=value" strings, kept one per line.
std::string set_text(const fs::path& file, const toml::node& v) {
  std::vector<std::string> items;
  if (auto s = v.as_string()) items.push_back(s->get());
  if (auto arr = v.as_array()) {
    for (const auto& item : *arr) {
      // A non-string entry fails the check below as an item without '='.
      items.push_back(item.is_string() ? item.as_string()->get() : std::string());
    }
  }
  if (items.empty()) items.push_back("");
  for (const auto& kv : items) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0 || kv.find('\n') != std::string::npos) {
      throw Error(fmt::format("{}: 'set' takes \"key=value\" strings, e.g. set = [\"p=0.8\"]",
                              where(file, v.source().begin.line)));
    }
  }
  return fmt::format("{}", fmt::join(items, "\n"));
}

}  // namespace

void read_settings(const fs::path& file, const toml::table& table, bool defaults, Settings& out,
                   const std::string& context) {
  for (const auto& [k, v] : table) {
    const std::string key(k.str());
    const std::int64_t line = v.source().begin.line;
    if (key == "name" && !defaults) continue;
    if (key == "out" || key == "quiet") {
      throw Error(
          fmt::format("{}: key '{}' in {} is set by the experiment (use the top-level "
                      "'out')",
                      where(file, line), key, context));
    }
    out[normalised(key)] = {key == "set" ? set_text(file, v) : value_text(file, key, v), line,
                            defaults};
  }
}

// Sorts each key to the run, the model or the policy; a key nothing takes is an error for a
// [[run]] key and a note for a [defaults] key (checked over all runs afterwards).
Classified classify(const fs::path& file, const std::string& run_name, const Settings& settings) {
  Classified c;
  auto text = [&](const char* key, const std::string& fallback) {
    auto it = settings.find(key);
    if (it == settings.end()) return fallback;
    c.used.insert(key);
    return it->second.value;
  };
  c.spec.model = text("model", "two_queue");
  c.spec.policy = text("policy", "sparse-sampling");
  const ComponentSpec model = parse_component_spec(c.spec.model, "model");
  const ComponentSpec policy = parse_component_spec(c.spec.policy, "policy");
  const ParamSchema& model_params = builtin_models().entry(model.name).params;
  const ParamSchema& policy_params = builtin_policies().entry(policy.name).params;
  ParamMap run_params;
  // A model parameter written twice (as its own key and inside `set`) is refused, as the
  // command line refuses --reward with --set reward=...: neither silently wins.
  std::map<std::string, std::int64_t> model_lines;
  auto put_model = [&](const std::string& key, const std::string& value, std::int64_t line) {
    if (auto [it, fresh] = model_lines.try_emplace(key, line); !fresh) {
      throw Error(fmt::format("{}: run '{}': {}", where(file, line), run_name, key), value,
                  fmt::format("a value set once (line {} sets it too)", it->second));
    }
    c.spec.model_params[key] = value;
  };
  for (const auto& [key, s] : settings) {
    c.lines[key] = s.line;
    if (key == "model" || key == "policy") continue;
    if (key == "plot") {
      c.plot = s.value == "true";
      c.used.insert(key);
      continue;
    }
    if (key == "set") {
      std::size_t start = 0;
      while (start <= s.value.size()) {
        const std::size_t end = std::min(s.value.find('\n', start), s.value.size());
        const std::string kv = s.value.substr(start, end - start);
        const auto eq = kv.find('=');
        put_model(normalised(kv.substr(0, eq)), kv.substr(eq + 1), s.line);
        start = end + 1;
      }
      c.used.insert(key);
      continue;
    }
    bool taken = false;
    if (run_schema().find(key)) {
      run_params[key] = s.value;
      taken = true;
    }
    if (model_params.find(key)) {
      put_model(key, s.value, s.line);
      taken = true;
    }
    if (policy_params.find(key)) {
      c.spec.policy_params[key] = s.value;
      taken = true;
    }
    if (taken) {
      c.used.insert(key);
    } else if (!s.from_defaults) {
      throw Error(fmt::format(
          "{}: unknown key '{}' in run '{}'; allowed: model, policy, plot, set, {}, the "
          "parameters of model {} ({}) and of policy {} ({})",
          where(file, s.line), key, run_name, fmt::join(run_schema().names(), ", "), model.name,
          fmt::join(model_params.names(), ", "), policy.name,
          policy_params.names().empty()
              ? "none"
              : fmt::format("{}", fmt::join(policy_params.names(), ", "))));
    }
  }
  const FieldNamer namer = [&](std::string_view key) {
    auto it = c.lines.find(std::string(key));
    const std::string at = it == c.lines.end() ? file.string() : where(file, it->second);
    return fmt::format("{}: run '{}': {}", at, run_name, key);
  };
  apply_run_params(c.spec, run_params, namer);
  return c;
}

}  // namespace stablerl::detail
