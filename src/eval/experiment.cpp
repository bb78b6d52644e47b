#include "stablerl/eval/experiment.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>
#include <fstream>
#include <map>
#include <set>

#include "settings.hpp"
#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/eval/sweep.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace fs = std::filesystem;
using detail::Classified;
using detail::Settings;
using detail::where;

namespace {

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
  if (s.warmup != d.warmup) add("warmup", std::to_string(s.warmup));
  if (s.levels != d.levels) add("levels", format_double_list(s.levels));
  if (s.control_variates) add("control_variates", "true");
  if (spec.budget != defaults.budget) add("budget", format_double(spec.budget));
  if (spec.delta) add("delta", format_double(*spec.delta));
  std::string out;
  for (const auto& a : args) {
    if (!out.empty()) out += ' ';
    out += quote_argument(a);
  }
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
      detail::read_settings(file, *v.as_table(), true, defaults, "[defaults]");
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
    detail::read_settings(file, t, false, settings, "run '" + *name + "'");
    Classified c = [&] {
      try {
        return detail::classify(file, *name, settings);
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
  // Every run's folder and what the plots need are checked before the first run starts, so a
  // foreign file in the last run's folder costs nothing.
  for (const auto& r : ex.runs) {
    try {
      check_run_folder(ex.out / r.name, "out");
      if (ex.plot) check_plot_possible(r.spec.simulation, "plot");
    } catch (const Error& e) {
      throw Error(fmt::format("run '{}': {}", r.name, e.what()));
    }
  }
  std::string md =
      "| run | policy | time-average sum_k q_k | max sum_k q_k | samples/decision | final delta | "
      "verdict |\n|---|---|---|---|---|---|---|\n";
  std::string csv = "run,policy,mean_l1,se_l1,max_l1,samples_per_decision,final_delta,verdict\n";
  for (const auto& r : ex.runs) {
    if (hooks.before) hooks.before(r);
    // The sweep engine's cell runner: an experiment is a list of named cells.
    const CellOutcome outcome = run_into_folder(r.spec, ex.out / r.name, {}, ex.plot, control);
    if (outcome.state == CellState::kFailed) {
      throw Error(fmt::format("run '{}' failed: {}", r.name, outcome.error));
    }
    if (!outcome.result) break;  // stopped before it ran (while its policy trained)
    const RunResult& result = *outcome.result;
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
