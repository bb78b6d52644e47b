#pragma once
// Sweeps: a base run and axes over any run, model or policy parameter (policy specs, network
// names, load, lambda, C, H, seed, ...), one run per cell of the axes' product. Each cell is
// keyed by the hash of its fully resolved parameters and written to OUT/cells/<key>/ as one
// unit, so a sweep resumes by construction: finished cells are skipped, interrupted ones run
// again, and any order of execution (threads, processes, MPI ranks) merges into the same
// results.csv.
//
//   name = "stability-region"
//   out = "out/sweeps/stability-region"     # default out/sweeps/<file name>
//   plot = true
//   zip = [["policy", "C"]]                 # optional: axes that move together
//   [base]                                  # settings of every cell that takes them
//   steps = 100000
//   every = 0
//   [axes]                                  # each a list of values; cells are the product
//   model = ["lu_kumar", "rybko_stolyar"]
//   load = [0.5, 0.7, 0.9]                  # networks: the largest station load
//   policy = ["priority:4,2,3,1", "lbfs", "maxweight"]
//   seed = [1, 2, 3, 4]
//
// Keys are those of experiment files (stablerl/eval/experiment.hpp). An axis key that a cell's
// model or policy does not take is an error naming its line (zip it with the axis it belongs
// to); a [base] key must be taken by some cell. Every cell is validated, and its cost
// estimated, before the first one runs.

#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "stablerl/eval/run.hpp"

namespace stablerl {

/// One cell of a sweep.
struct SweepCell {
  std::size_t index = 0;                                  ///< position in the product
  std::vector<std::pair<std::string, std::string>> axes;  ///< axis name and value, in order
  RunSpec spec;
  RunEstimate estimate;
  std::string key;  ///< 16 hex digits of the hash of estimate.fingerprint
};

/// A parsed and validated sweep file.
struct Sweep {
  std::string name, description;
  std::filesystem::path file, out;
  bool plot = false;
  std::vector<std::string> axes;
  std::vector<std::vector<std::string>> zipped;  ///< the zip groups, by axis name
  std::vector<SweepCell> cells;
  /// A hash of every cell's key: what OUT/sweep.json records.
  std::string fingerprint() const;
  /// Estimated generative-model samples over all cells (the cost guard's per-decision
  /// estimates times steps times replications).
  double estimated_samples() const;
};

/// Reads `file` (untrusted: errors name file and line) and validates every cell.
Sweep load_sweep(const std::filesystem::path& file, const std::string& out_override = {});

/// Where a cell lives, and what state it is in there.
enum class CellState { kMissing, kDone, kInterrupted, kFailed };
std::string to_string(CellState state);
std::filesystem::path cell_path(const Sweep& sweep, const SweepCell& cell);
CellState cell_state(const Sweep& sweep, const SweepCell& cell);

/// The result of running one cell.
struct CellOutcome {
  CellState state = CellState::kMissing;
  std::string error;   ///< for kFailed
  double seconds = 0;  ///< wall time of the run
  /// The run itself when it finished or was interrupted (its figures for a caller's table).
  std::shared_ptr<const RunResult> result;
};

/// Runs `spec` into the folder `dir` as one unit (with `extras`: further files as name and
/// content). Bad input is not an outcome but an exception; a failure while running (memory, a
/// budget overrun) is kFailed with its message; a stop through `control` is kInterrupted.
CellOutcome run_into_folder(const RunSpec& spec, const std::filesystem::path& dir,
                            const std::vector<std::pair<std::string, std::string>>& extras,
                            bool plot, const RunControl& control);

/// Runs one cell: OUT/cells/<key>/ when it finishes or is interrupted, <key>.failed with the
/// error when it fails. `threads` replaces the cell's thread count when > 0.
CellOutcome run_cell(const Sweep& sweep, const SweepCell& cell, const RunControl& control,
                     int threads = 0);

/// Throws stablerl::Error unless OUT is new (not when `merging`) or holds only a sweep's files
/// (sweep.json, cells/, results.csv, results.md, plots/) recorded by this sweep (any sweep's
/// with `force`): the sweep's results never overwrite a user's file. Reads nothing else.
void check_sweep_folder(const Sweep& sweep, bool merging, bool force);

/// check_sweep_folder, then records the sweep in OUT/sweep.json; refuses (stablerl::Error) an OUT
/// that holds another sweep's cells unless `force`. Removes temporary folders that dead processes
/// left.
void prepare_sweep_folder(const Sweep& sweep, bool force);

/// Cell indices to run, from a shared source (an atomic counter, or MPI across ranks).
using NextCell = std::function<std::optional<std::size_t>()>;

/// Runs the cells `next` hands out that are not done (failed ones only with retry_failed) on
/// `workers` threads (cells in parallel, each with its own replications in parallel under
/// oneTBB, which keeps the total at the cores). `after` sees every cell that ran.
struct SweepRunOptions {
  bool retry_failed = false;
  int workers = 1;
  int cell_threads = 0;  ///< per cell, 0: the cell's own setting
};
void run_cells(const Sweep& sweep, const NextCell& next, const SweepRunOptions& options,
               const RunControl& control,
               const std::function<void(const SweepCell&, const CellOutcome&)>& after = {});

/// results.csv (one row per cell, identical however the cells were run), results.md (with the
/// time per decision), and with `plot` the cost-vs-load and stability-region charts of every
/// model when the sweep has a load axis. Reads the cell folders back (untrusted).
struct MergeReport {
  std::size_t done = 0, failed = 0, missing = 0;
  std::vector<std::filesystem::path> written;
  std::string markdown;
};
MergeReport merge_sweep(const Sweep& sweep, bool plot);

/// One self-contained command per cell, for job arrays: "stablerl sweep FILE --cell K".
std::vector<std::string> cell_commands(const Sweep& sweep);

/// The cell index source for one process: an atomic counter over [0, n).
NextCell local_cells(std::size_t n);

}  // namespace stablerl
