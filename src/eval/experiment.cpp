#include "stablerl/eval/experiment.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>
#include <fstream>
#include <map>
#include <set>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace fs = std::filesystem;

namespace {

// A key's text value and where it was written.
struct Setting {
  std::string value;
  std::int64_t line = 0;
  bool from_defaults = false;
};
using Settings = std::map<std::string, Setting>;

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
      out += (k ? "," : "") + value_text(file, key, item);
      if (k + 1 == arr->size()) return out;
    }
  }
  throw Error(
      fmt::format("{}: key '{}' has a value of an unsupported type (allowed: string, "
                  "number, boolean, or an array of them)",
                  where(file, v.source().begin.line), key));
}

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

struct Classified {
  RunSpec spec;
  std::set<std::string> used;  // keys some component took
  std::map<std::string, std::int64_t> lines;
  bool plot = false;
};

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
        c.spec.model_params[normalised(kv.substr(0, eq))] = kv.substr(eq + 1);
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
      c.spec.model_params[key] = s.value;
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

bool valid_run_name(const std::string& name) {
  if (name.empty() || name == "." || name == ".." || name == "summary.md" ||
      name == "summary.csv") {
    return false;
  }
  return name.find_first_not_of(
             "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.") ==
         std::string::npos;
}

}  // namespace

std::string equivalent_command(const RunSpec& spec) {
  std::vector<std::string> args{"stablerl", "run", "--model", spec.model, "--policy", spec.policy};
  auto add = [&](const std::string& key, const std::string& value) {
    args.push_back(flag_name(key));
    args.push_back(value);
  };
  for (const auto& [k, v] : spec.model_params) add(k, v);
  for (const auto& [k, v] : spec.policy_params) add(k, v);
  const RunSpec defaults;
  const SimulationConfig& s = spec.simulation;
  const SimulationConfig& d = defaults.simulation;
  if (s.steps != d.steps) add("steps", std::to_string(s.steps));
  if (s.reps != d.reps) add("reps", std::to_string(s.reps));
  if (s.seed != d.seed) add("seed", std::to_string(s.seed));
  if (s.threads != d.threads) add("threads", std::to_string(s.threads));
  if (s.every != d.every) add("every", std::to_string(s.every));
  if (s.levels != d.levels) add("levels", format_double_list(s.levels));
  if (spec.budget != defaults.budget) add("budget", format_double(spec.budget));
  if (spec.delta) add("delta", format_double(*spec.delta));
  std::string out;
  for (const auto& a : args) out += (out.empty() ? "" : " ") + quote_argument(a);
  return out;
}

Experiment load_experiment(const fs::path& file, const std::string& out_override,
                           bool plot_override) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) {
    throw Error("experiment file", file.string(), "a TOML file (this is a directory)");
  }
  toml::table doc;
  try {
    doc = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    if (!std::ifstream(file)) throw Error("experiment file", file.string(), "a readable TOML file");
    throw Error(fmt::format("{}: {}", where(file, e.source().begin.line), e.description()));
  }
  Experiment ex;
  ex.file = file;
  ex.plot = plot_override;
  std::string out = out_override;
  Settings defaults;
  const toml::array* runs = nullptr;
  for (const auto& [k, v] : doc) {
    const std::string key(k.str());
    const std::int64_t line = v.source().begin.line;
    if (key == "name" || key == "description") {
      if (!v.is_string())
        throw Error(fmt::format("{}: '{}' must be a string", where(file, line), key));
      (key == "name" ? ex.name : ex.description) = v.as_string()->get();
    } else if (key == "out") {
      if (!v.is_string()) throw Error(fmt::format("{}: 'out' must be a string", where(file, line)));
      if (out.empty()) out = v.as_string()->get();
    } else if (key == "plot") {
      if (!v.is_boolean()) {
        throw Error(fmt::format("{}: 'plot' must be true or false", where(file, line)));
      }
      ex.plot = ex.plot || v.as_boolean()->get();
    } else if (key == "defaults") {
      if (!v.is_table())
        throw Error(fmt::format("{}: 'defaults' must be a table", where(file, line)));
      read_settings(file, *v.as_table(), true, defaults, "[defaults]");
    } else if (key == "run") {
      runs = v.as_array();
      if (!runs || !runs->is_array_of_tables()) {
        throw Error(
            fmt::format("{}: 'run' must be an array of tables ([[run]])", where(file, line)));
      }
    } else {
      throw Error(
          fmt::format("{}: unknown key '{}'; allowed: name, description, out, plot, defaults, run",
                      where(file, line), key));
    }
  }
  if (!runs || runs->empty()) {
    throw Error("experiment file", file.string(), "a file with at least one [[run]]");
  }
  ex.out = out.empty() ? fs::path("out") / file.stem() : fs::path(out);

  std::set<std::string> used_defaults;
  for (const auto& node : *runs) {
    const toml::table& t = *node.as_table();
    const std::int64_t line = node.source().begin.line;
    auto name = t["name"].value<std::string>();
    if (!name || !valid_run_name(*name)) {
      throw Error(fmt::format(
          "{}: every [[run]] needs a name made of letters, digits, '-', '_' or '.' (it names "
          "the run's folder; not '.', '..', summary.md or summary.csv)",
          where(file, line)));
    }
    for (const auto& r : ex.runs) {
      if (r.name == *name) {
        throw Error(fmt::format("{}: run name '{}' is used twice", where(file, line), *name));
      }
    }
    Settings settings = defaults;
    read_settings(file, t, false, settings, "run '" + *name + "'");
    Classified c = [&] {
      try {
        return classify(file, *name, settings);
      } catch (const Error& e) {
        if (std::string(e.what()).rfind(file.string(), 0) == 0) throw;
        throw Error(fmt::format("{}: run '{}': {}", where(file, line), *name, e.what()));
      }
    }();
    for (const auto& key : c.used) {
      if (defaults.count(key)) used_defaults.insert(key);
    }
    c.spec.command = "";
    ex.runs.push_back({*name, std::move(c.spec)});
    if (c.plot) ex.plot = true;
  }
  for (const auto& [key, s] : defaults) {
    if (!used_defaults.count(key)) {
      throw Error(fmt::format(
          "{}: unknown key '{}' in [defaults]: no run's model, policy or settings take it",
          where(file, s.line), key));
    }
  }
  // Every run is checked before the first starts, so a typo in the last run costs nothing.
  for (auto& r : ex.runs) {
    r.spec.command = equivalent_command(r.spec);
    try {
      validate_run(r.spec, [&](std::string_view key) { return std::string(key); });
    } catch (const Error& e) {
      throw Error(fmt::format("{}: run '{}': {}", file.string(), r.name, e.what()));
    }
  }
  return ex;
}

std::string run_experiment(const Experiment& ex, const RunControl& control,
                           const ExperimentHooks& hooks) {
  ensure_directory("out", ex.out);
  const FolderLock lock(ex.out, "out");  // one experiment at a time writes this folder
  std::string md =
      "| run | policy | time-average sum_k q_k | max sum_k q_k | samples/decision | final delta | "
      "verdict |\n|---|---|---|---|---|---|---|\n";
  std::string csv = "run,policy,mean_l1,se_l1,max_l1,samples_per_decision,final_delta,verdict\n";
  for (const auto& r : ex.runs) {
    if (hooks.before) hooks.before(r);
    RunResult result = run(r.spec, control);
    RunFolderOptions options;
    options.plot = ex.plot && !result.simulation.interrupted;
    write_run_folder(ex.out / r.name, result, options);
    if (hooks.after) hooks.after(r, result);
    const Aggregate& a = result.aggregate;
    std::string delta = "-";
    for (const auto& [name, m] : a.policy_figures) {
      if (name == "final_delta") delta = fmt::format("{:.3g}", m.mean);
    }
    const std::string verdict = result.stability ? result.stability->verdict : "-";
    md += fmt::format("| {} | {} | {:.4g} +- {:.2g} | {:.4g} | {:.4g} | {} | {} |\n", r.name,
                      result.policy->name(), a.time_avg_l1.mean, a.time_avg_l1.se, a.max_l1,
                      a.samples_per_decision, delta, verdict);
    csv += fmt::format("{},{},{},{},{},{},{},{}\n", r.name, result.policy->name(),
                       a.time_avg_l1.mean, a.time_avg_l1.se, a.max_l1, a.samples_per_decision,
                       delta == "-" ? "" : delta, verdict);
    if (result.simulation.interrupted) break;
  }
  write_file_atomic(ex.out / "summary.md", md);
  write_file_atomic(ex.out / "summary.csv", csv);
  return md;
}

}  // namespace stablerl
