// `stablerl experiment FILE`: every [[run]] of a TOML file (the format is described in
// stablerl/eval/experiment.hpp), validated up front, run in order, tabulated.

#include <iostream>

#include "cli_common.hpp"
#include "stablerl/eval/experiment.hpp"

namespace stablerl::cli {
namespace {

struct ExperimentArgs {
  std::string file;
  std::string out;
  bool plot = false;
};

int execute(const ExperimentArgs& a) {
  const Experiment ex = load_experiment(a.file, a.out, a.plot);
  install_stop_handlers();
  ExperimentHooks hooks;
  hooks.before = [](const ExperimentRun& r) {
    std::cout << "run      " << r.name << ": " << r.spec.command << "\n";
  };
  hooks.after = [](const ExperimentRun&, const RunResult& result) {
    if (result.stability) {
      std::cout << "         " << result.stability->verdict << ": " << result.stability->reason
                << "\n";
    }
  };
  const std::string md = run_experiment(ex, {&g_stop_requested, nullptr}, hooks);
  std::cout << "\n" << md << "wrote    " << (ex.out / "summary.md").string() << "\n";
  if (g_stop_requested.load()) {
    std::cerr << "interrupted: the runs finished so far were written\n";
    return 128 + stop_signal();
  }
  return 0;
}

}  // namespace

Runner add_experiment_command(CLI::App& app) {
  auto args = std::make_shared<ExperimentArgs>();
  CLI::App* cmd = app.add_subcommand("experiment", "run every [[run]] of a TOML experiment file");
  cmd->add_option("file", args->file,
                  "the experiment file, e.g. experiments/adaptive-two-queue.toml")
      ->required();
  cmd->add_option("--out", args->out, "output folder (default: the file's 'out')");
  cmd->add_flag("--plot", args->plot, "render every run's plots");
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
