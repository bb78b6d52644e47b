// `stablerl sweep FILE`: every cell of a sweep file (stablerl/eval/sweep.hpp), resumable, on
// this machine's cores or across MPI ranks (`mpirun -n N build/stablerl sweep FILE`), merged
// into OUT/results.csv, results.md and the charts. `--list` prints one self-contained command
// per cell (`--cell K`) for job arrays; `--merge` gathers what the cells wrote.

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <mutex>
#include <thread>

#include "cell_source.hpp"
#include "cli_common.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/gnuplot_script.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/eval/sweep.hpp"

namespace stablerl::cli {
namespace {

struct SweepArgs {
  std::string file, out;
  bool list = false, merge = false, retry_failed = false, force = false, plot = false;
  std::int64_t cell = -1;
};

// Cost of a cell in rough units of work, for the time left.
double work_of(const SweepCell& c) {
  return c.estimate.decisions * (1 + c.estimate.samples_per_decision / 20);
}

std::string duration(double seconds) {
  if (!(seconds >= 0) || seconds > 1e7) return "?";
  const auto s = static_cast<long>(seconds);
  if (s >= 3600) return fmt::format("{}h{:02}m", s / 3600, s / 60 % 60);
  if (s >= 60) return fmt::format("{}m{:02}s", s / 60, s % 60);
  return fmt::format("{}s", s);
}

int execute(const SweepArgs& a) {
  const Sweep sweep = load_sweep(a.file, a.out);
  const bool plot = a.plot || sweep.plot;
  if (a.list) {
    for (const auto& c : cell_commands(sweep)) std::cout << c << "\n";
    return 0;
  }
  if (plot && !gnuplot_available()) {
    throw Error(a.plot ? "--plot" : "plot", "gnuplot",
                "gnuplot on PATH to draw the charts (scripts/install-deps.sh installs "
                "gnuplot-nox), or no plots");
  }
  if (a.merge) {
    check_sweep_folder(sweep, true, a.force);
    const MergeReport r = merge_sweep(sweep, plot);
    std::cout << fmt::format("merged   {} cells done, {} failed, {} missing\n", r.done, r.failed,
                             r.missing);
    for (const auto& p : r.written) std::cout << "wrote    " << p.string() << "\n";
    return 0;
  }
  if (a.cell >= 0) {
    if (static_cast<std::size_t>(a.cell) >= sweep.cells.size()) {
      throw Error("--cell", std::to_string(a.cell),
                  fmt::format("a cell index in [0, {})", sweep.cells.size()));
    }
    prepare_sweep_folder(sweep, a.force);
    install_stop_handlers();
    const SweepCell& c = sweep.cells[static_cast<std::size_t>(a.cell)];
    const CellOutcome out = run_cell(sweep, c, {&g_stop_requested, nullptr});
    std::cout << fmt::format("cell {} ({}): {}{}\n", c.index, c.key, to_string(out.state),
                             out.error.empty() ? std::string() : fmt::format(": {}", out.error));
    if (out.state == CellState::kInterrupted) return 128 + stop_signal();
    return out.state == CellState::kDone ? 0 : 1;
  }

  std::unique_ptr<CellSource> source = make_cell_source(sweep.cells.size());
  const bool root = source->rank == 0;
  // Every rank checks the folder (read-only, the same answer on a shared file system), so that
  // a bad --out stops all of them instead of leaving the others waiting at the barrier.
  check_sweep_folder(sweep, false, a.force);
  if (root) prepare_sweep_folder(sweep, a.force);
  source->barrier();  // the folder exists before any rank writes a cell
  std::size_t already = 0;
  double total_work = 0;
  for (const auto& c : sweep.cells) {
    if (cell_state(sweep, c) == CellState::kDone) {
      ++already;
    } else {
      total_work += work_of(c);
    }
  }
  if (root) {
    std::cout << fmt::format(
        "sweep    {}: {} cells ({} done already), about {:.3g} samples and {:.3g} decisions in "
        "all, {} rank{}\n",
        sweep.name, sweep.cells.size(), already, sweep.estimated_samples(),
        [&] {
          double d = 0;
          for (const auto& c : sweep.cells) d += c.estimate.decisions;
          return d;
        }(),
        source->size, source->size > 1 ? "s" : "");
  }
  install_stop_handlers();
  const bool terminal = ::isatty(STDERR_FILENO) && root;
  const auto start = std::chrono::steady_clock::now();
  std::mutex mu;
  std::size_t ran = 0, failed = 0;
  double work_done = 0;
  auto after = [&](const SweepCell& c, const CellOutcome& out) {
    std::lock_guard lock(mu);
    ++ran;
    failed += out.state == CellState::kFailed;
    if (out.state == CellState::kFailed) {
      std::cerr << (terminal ? "\r" : "")
                << fmt::format("failed   cell {}: {}\n", c.index, out.error);
    }
    work_done += work_of(c);
    if (!terminal) return;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double left = work_done > 0 ? elapsed * (total_work - work_done) / work_done : -1;
    std::cerr << fmt::format("\rcells    {}/{} done, {} failed, about {} left   ", already + ran,
                             sweep.cells.size(), failed, source->size > 1 ? "?" : duration(left));
  };
  SweepRunOptions options;
  options.retry_failed = a.retry_failed;
  // One process: cells in parallel on the cores (their replications nest under oneTBB). Under
  // MPI: one cell at a time per rank, one thread each, the ranks being the parallelism.
  options.workers =
      source->size > 1 ? 1 : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  options.cell_threads = source->size > 1 ? 1 : 0;
  run_cells(sweep, source->next, options, {&g_stop_requested, nullptr}, after);
  if (terminal) std::cerr << "\n";
  source->barrier();
  if (!root) return g_stop_requested.load() ? 128 + stop_signal() : 0;
  const MergeReport r = merge_sweep(sweep, plot);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << fmt::format("cells    {} done, {} failed, {} missing ({} run now, {:.3g} s)\n",
                           r.done, r.failed, r.missing, ran, seconds);
  for (const auto& p : r.written) std::cout << "wrote    " << p.string() << "\n";
  if (g_stop_requested.load()) {
    std::cerr << "interrupted: the finished cells are kept; run the same command to resume\n";
    return 128 + stop_signal();
  }
  return 0;
}

}  // namespace

Runner add_sweep_command(CLI::App& app) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* cmd = app.add_subcommand("sweep", "run a sweep file's cells (resumable, MPI-aware)");
  cmd->add_option("file", args->file, "the sweep file, e.g. sweeps/smoke.toml")->required();
  cmd->add_option("--out", args->out, "output folder (default: the file's 'out')");
  cmd->add_flag("--list", args->list, "print one command per cell (for job arrays)");
  cmd->add_option("--cell", args->cell, "run only cell K")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--merge", args->merge, "merge the cells already run into the results");
  cmd->add_flag("--retry-failed", args->retry_failed, "run failed cells again");
  cmd->add_flag("--force", args->force, "use an --out that holds another sweep's cells");
  cmd->add_flag("--plot", args->plot, "draw the charts (the file's plot = true does too)");
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
