// `stablerl run`: one run through the library's run API. Every option comes from a registry's
// typed parameter description (run_schema, the models', the policies'); this file only parses
// and prints.

#include <fmt/format.h>

#include <iostream>
#include <map>
#include <optional>
#include <set>

#include "cli_common.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/interrupted.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/quadratic_file.hpp"

namespace stablerl::cli {
namespace {

struct RunArgs {
  std::string model = "two_queue";
  std::string policy = "sparse-sampling";
  std::vector<std::string> set;
  std::string out = "out/run";
  std::string save_policy;
  bool quiet = false;
  bool plot = false;
  /// Every registry parameter by name; only the options given on the command line count.
  ParamOptions params;
};

int execute(const RunArgs& a, const std::string& command) {
  RunSpec spec;
  spec.model = a.model;
  spec.policy = a.policy;
  spec.command = command;
  const ComponentSpec model = parse_component_spec(a.model, "--model");
  const ComponentSpec policy = parse_component_spec(a.policy, "--policy");
  const ParamSchema& model_params = builtin_models().entry(model.name).params;
  const ParamSchema& policy_params = builtin_policies().entry(policy.name).params;
  ParamMap run_params;
  for (const auto& [name, value] : a.params.given()) {
    bool taken = false;
    if (run_schema().find(name)) {
      run_params[name] = value;
      taken = true;
    }
    if (model_params.find(name)) {
      spec.model_params[name] = value;
      taken = true;
    }
    if (policy_params.find(name)) {
      spec.policy_params[name] = value;
      taken = true;
    }
    if (!taken) {
      throw Error(flag_name(name), value,
                  fmt::format("an option of model {} ({}) or policy {} ({})", model.name,
                              model_params.defs().empty()
                                  ? std::string("no parameters")
                                  : fmt::format("{}", fmt::join(model_params.names(), ", ")),
                              policy.name,
                              policy_params.defs().empty()
                                  ? std::string("no parameters")
                                  : fmt::format("{}", fmt::join(policy_params.names(), ", "))));
    }
  }
  ParamMap set;
  add_set_options(a.set, set);
  for (const auto& [key, value] : set) {
    if (spec.model_params.count(key)) {
      throw Error("--set", key + "=" + value, "a parameter not also given as " + flag_name(key));
    }
    spec.model_params[key] = value;
  }
  const FieldNamer namer = [](std::string_view name) { return flag_name(name); };
  apply_run_params(spec, run_params, namer);

  // Everything is checked (cost guard and --out included) before any time is spent: building
  // the policy can itself take time (policy-search trains).
  // --out is normalised first ("o/x/" and "o/x/." are o/x), so that the lock and the
  // temporary folder land beside it, and what the plots need is checked before the run.
  const std::filesystem::path out =
      a.out.empty() ? std::filesystem::path() : run_folder_path(a.out, "--out");
  if (!out.empty()) check_run_folder(out, "--out");
  if (a.plot) check_plot_possible(spec.simulation, "--plot");
  if (!a.save_policy.empty()) {
    // Checked before the training: the policy's kind and the file's folder.
    const std::string kind = parse_component_spec(a.policy, "--policy").name;
    if (!saves_quadratic_policy(kind)) {
      throw Error("--save-policy", a.save_policy,
                  "a file for a quadratic, policy-search or planner policy (not " + kind + ")");
    }
    const std::filesystem::path parent = std::filesystem::path(a.save_policy).parent_path();
    if (!parent.empty() && !std::filesystem::is_directory(parent)) {
      throw Error("--save-policy", a.save_policy, "a file in an existing folder");
    }
  }
  // Ctrl-C while a policy trains (policy-search, planner) stops the training at once.
  install_stop_handlers();
  RunResult result;
  try {
    result = prepare_run(spec, namer, &g_stop_requested,
                         a.quiet ? TrainingCallback{} : training_printer());
  } catch (const Interrupted&) {
    std::cerr << "\ninterrupted while the policy trained: nothing was simulated or written\n";
    return 128 + stop_signal();
  }
  if (!a.save_policy.empty()) {
    save_quadratic_policy(a.save_policy,
                          quadratic_policy_file(*result.model, *result.policy, "--save-policy"),
                          "--save-policy");
    if (!a.quiet) std::cout << "saved    " << a.save_policy << "\n";
  }
  std::optional<FolderLock> lock;
  if (!out.empty()) {
    check_run_folder(out, "--out");
    lock.emplace(out, "--out");  // a second run into the same folder is refused while we run
  }

  std::atomic<std::uint64_t> progress{0};
  {
    ProgressBar bar(progress, spec.simulation.steps * spec.simulation.reps);
    simulate_run(result, {&g_stop_requested, &progress});
  }
  std::vector<std::filesystem::path> written;
  if (!a.out.empty()) {
    RunFolderOptions options;
    options.plot = a.plot && !result.simulation.interrupted;
    written = write_run_folder(out, result, options);
  }
  if (!a.quiet) {
    std::cout << human_summary(result);
    for (const auto& p : written) std::cout << "wrote    " << p.string() << "\n";
  }
  if (result.simulation.interrupted) {
    std::cerr << "interrupted: partial results (" << result.aggregate.decisions
              << " decisions) were written\n";
    return 128 + stop_signal();
  }
  return 0;
}

// One option per parameter name across the run, the models and the policies. A CLI11
// validator checks it at parse time when every declaration agrees on type and range;
// otherwise the chosen model or policy checks it when the run is prepared.
void add_parameter_options(CLI::App& cmd, RunArgs& args) {
  struct Declared {
    const ParamDef* def;
    std::vector<std::string> owners;
    bool uniform = true;       // one type and range: validated at parse time
    bool same_default = true;  // one default: shown in the help
  };
  std::vector<std::string> order;
  std::map<std::string, Declared> all;
  auto declare = [&](const ParamSchema& schema, const std::string& owner) {
    for (const auto& d : schema.defs()) {
      auto [it, fresh] = all.try_emplace(d.name(), Declared{&d, {}, true, true});
      if (fresh) order.push_back(d.name());
      it->second.owners.push_back(owner);
      it->second.uniform = it->second.uniform && it->second.def->same_contract(d);
      it->second.same_default =
          it->second.same_default && it->second.def->default_text() == d.default_text();
    }
  };
  declare(run_schema(), "");
  for (const auto& e : builtin_models().entries()) declare(e.params, e.name);
  for (const auto& e : builtin_policies().entries()) declare(e.params, e.name);
  for (const std::string& name : order) {
    const Declared& d = all.at(name);
    std::string help = d.def->help();
    std::vector<std::string> owners;
    for (const auto& o : d.owners) {
      if (!o.empty()) owners.push_back(o);
    }
    if (!owners.empty() && owners.size() <= 4) {
      help += fmt::format(" [{}]", fmt::join(owners, ", "));
    } else if (!owners.empty()) {
      help += fmt::format(" [{}, ... ({} in all)]",
                          fmt::join(owners.begin(), owners.begin() + 3, ", "), owners.size());
    }
    if (d.uniform && d.same_default && d.def->default_text() && d.def->type() != ParamType::kBool) {
      help += " (default " + *d.def->default_text() + ")";
    }
    add_param_option(cmd, *d.def, help, d.uniform, args.params);
  }
}

}  // namespace

Runner add_run_command(CLI::App& app, const std::string& command) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand("run", "simulate a model under a policy");
  cmd->add_option("--model", args->model,
                  fmt::format("model name or spec, e.g. two_queue(lambda=[0.7,0.155]); one of {}",
                              fmt::join(builtin_models().names(), ", ")))
      ->capture_default_str();
  cmd->add_option("--policy", args->policy,
                  fmt::format("policy name or spec, e.g. priority:2,1 or sparse-sampling(C=8); "
                              "one of {}",
                              fmt::join(builtin_policies().names(), ", ")))
      ->capture_default_str();
  cmd->add_option("--set", args->set, "any model parameter, key=value (repeatable)");
  add_parameter_options(*cmd, *args);
  cmd->add_option("--out", args->out, "output folder ('' writes nothing)")->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "print nothing on success");
  cmd->add_flag("--plot", args->plot, "render PNG plots into OUT/plots at the end (gnuplot)");
  cmd->add_option("--save-policy", args->save_policy,
                  "write the trained policy (quadratic, policy-search, planner) to this file "
                  "before the simulation; run it again with --policy 'quadratic(file=FILE)'");
  cmd->footer("`stablerl list models` and `stablerl list policies` show every parameter.");
  return [args, command] { return execute(*args, command); };
}

}  // namespace stablerl::cli
