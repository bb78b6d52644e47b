#pragma once
// Helpers shared by the subcommands of the stablerl command.

#include <atomic>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "stablerl/core/param_spec.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl::cli {

/// Set by SIGINT or SIGTERM once install_stop_handlers() ran; long loops poll it, and the run
/// writes what it has before exiting with 128 + the signal's number.
extern std::atomic<bool> g_stop_requested;
void install_stop_handlers();
/// The signal that set g_stop_requested (SIGINT if none did).
int stop_signal();

/// argv joined with shell quoting, as recorded in summaries.
std::string command_line(int argc, char** argv);

/// Adds every "key=value" of a repeatable --set option to `params`; throws naming --set.
void add_set_options(const std::vector<std::string>& set, ParamMap& params);

/// Option values by parameter name, filled by CLI11 as it parses.
struct ParamOptions {
  std::map<std::string, std::string> values;
  std::map<std::string, CLI::Option*> options;
  /// The values of the options given on the command line.
  ParamMap given() const;
};

/// Adds the option `--name` (flag_name) for a parameter: a flag for a bool, else a value option
/// showing the type; with `validate`, CLI11 checks the value by def.parse at parse time and
/// reports `--name: got 'VALUE', allowed: ...`.
CLI::Option* add_param_option(CLI::App& cmd, const ParamDef& def, const std::string& help,
                              bool validate, ParamOptions& into);

/// A textual progress bar on stderr, drawn only when stderr is a terminal.
class ProgressBar {
 public:
  ProgressBar(const std::atomic<std::uint64_t>& done, std::uint64_t total);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

 private:
  struct Impl;
  Impl* impl_;
};

// Training progress on stderr: "training  restart 1/2, round 3/12: 25% done, best reward
// -13.2 per step, about 1m20s left", redrawn in place on a terminal, else one line at most
// every 10 seconds (and the last).
stablerl::TrainingCallback training_printer();

// Subcommands: each registers its options on `app` and returns the function that runs it.
using Runner = std::function<int()>;
Runner add_run_command(CLI::App& app, const std::string& command);
Runner add_theory_command(CLI::App& app);
Runner add_bench_command(CLI::App& app);
Runner add_plot_command(CLI::App& app);
Runner add_experiment_command(CLI::App& app);
Runner add_network_command(CLI::App& app);
Runner add_solve_command(CLI::App& app);
Runner add_list_command(CLI::App& app);
Runner add_sweep_command(CLI::App& app);

}  // namespace stablerl::cli
