#pragma once
// Experiment files: a TOML list of runs, each turned straight into a RunSpec (no command-line
// round trip) and validated, all of them, before the first one starts.
//
//   name = "adaptive-two-queue"          # optional
//   description = "..."                  # optional
//   out = "out/adaptive-two-queue"       # default out/<file name without .toml>
//   plot = true                          # render each run's plots
//   [defaults]                           # settings shared by the runs that take them
//   lambda = [0.7, 0.155]
//   steps = 20000
//   [[run]]
//   name = "longest-queue"               # required, unique: the run's folder
//   policy = "longest-queue"
//
// A key is `model`, `policy`, `plot`, `set` (a list of "key=value" model parameters), a run
// parameter (steps, reps, seed, threads, every, levels, budget, delta) or a parameter of the
// run's model or policy (lambda, C, H_max, ...; '-' may stand for '_', as on the command line).
// A key in a [[run]] that nothing takes is an error naming its line; a [defaults] key applies to
// the runs whose model or policy takes it and is an error only when no run does.

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "stablerl/eval/run.hpp"

namespace stablerl {

/// One run of an experiment.
struct ExperimentRun {
  std::string name;  ///< its folder under the experiment's out
  RunSpec spec;
};

/// A parsed and validated experiment file.
struct Experiment {
  std::string name, description;
  std::filesystem::path file, out;
  bool plot = false;
  std::vector<ExperimentRun> runs;
};

/// Reads `file` (untrusted: every error names file and line) and validates every run.
/// out_override and plot_override replace the file's `out` and `plot` when set.
Experiment load_experiment(const std::filesystem::path& file, const std::string& out_override = {},
                           bool plot_override = false);

/// Hooks for a caller that prints progress.
struct ExperimentHooks {
  std::function<void(const ExperimentRun&)> before;
  std::function<void(const ExperimentRun&, const RunResult&)> after;
};

/// Runs every run in order, writes each into out/NAME as one unit, then out/summary.md and
/// out/summary.csv; returns the markdown table. Stops at the first interrupted run (its folder
/// is written) and returns what it has.
std::string run_experiment(const Experiment& experiment, const RunControl& control = {},
                           const ExperimentHooks& hooks = {});

/// The `stablerl run` command equivalent to a spec (what summaries record).
std::string equivalent_command(const RunSpec& spec);

}  // namespace stablerl
