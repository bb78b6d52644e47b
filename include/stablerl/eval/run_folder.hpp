#pragma once
// A run folder (summary.json, trajectory.csv, diagnostics.json, plots/) is written as one unit:
// everything goes into a temporary sibling folder first, which then takes the folder's place in
// one rename (an atomic exchange where the file system offers it). A reader, a crash or a full
// disk never leaves new files beside old ones. A folder is only ever replaced when it holds
// nothing but a run's files, so a mistyped --out cannot wipe unrelated data.

#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "stablerl/eval/plot.hpp"
#include "stablerl/eval/run.hpp"

namespace stablerl {

struct RunFolderOptions {
  bool plot = false;  ///< render the PNG plots into plots/ (gnuplot)
  PlotOptions plot_options;
  /// Further files written into the folder with the run's (name, content): a sweep's cell.json.
  std::vector<std::pair<std::string, std::string>> extras;
};

/// A folder from the text a user gave: lexically normalised, without a trailing '/' or '/.',
/// and absolute where it has no name of its own ("." or ".."). Throws stablerl::Error naming
/// `field` for an empty text or the root.
std::filesystem::path folder_path(const std::filesystem::path& text, std::string_view field);

/// The folder a run writes, from the text a user gave (--out): lexically normalised, without
/// the trailing '/' or '/.' that tab completion leaves, so that the lock and the temporary
/// folder land beside it. Throws stablerl::Error naming `field` for an empty text, the root,
/// or a folder that holds the current directory (a run replaces its folder as a whole).
std::filesystem::path run_folder_path(const std::filesystem::path& text, std::string_view field);

/// Throws stablerl::Error naming `field` unless a run with simulation settings `c` could be
/// plotted: gnuplot on PATH and trajectory rows to draw (every >= 1). Call it before the run.
void check_plot_possible(const SimulationConfig& c, std::string_view field);

/// Throws stablerl::Error naming `field` unless a run could later be written to `dir`: it does
/// not exist (its parent folder is then created), or is a folder of an earlier run, or empty.
/// Call it before a long run so that a bad --out fails fast.
void check_run_folder(const std::filesystem::path& dir, std::string_view field);

/// Holds a folder for one process: the lock file .NAME.lock beside it records the owner's pid.
/// A second holder is refused while the owner lives; the lock of a process that died is taken
/// over. Released (the file removed) on destruction.
class FolderLock {
 public:
  /// Throws stablerl::Error naming `field` when a live process holds `dir`.
  FolderLock(const std::filesystem::path& dir, std::string_view field);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;
  const std::filesystem::path& path() const { return lock_; }

 private:
  std::filesystem::path lock_;
};

/// Writes the run into `dir` as one unit; returns the paths written (inside `dir`). When the
/// plots fail after the run's files were written, the files are kept (without plots/) and the
/// Error says so.
std::vector<std::filesystem::path> write_run_folder(const std::filesystem::path& dir,
                                                    const RunResult& run,
                                                    const RunFolderOptions& options = {});

}  // namespace stablerl
