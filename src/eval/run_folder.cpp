#include "stablerl/eval/run_folder.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/gnuplot_script.hpp"
#include "stablerl/eval/report.hpp"

namespace stablerl {
namespace fs = std::filesystem;

namespace {

// The entries a run folder may hold; anything else means the folder is not ours to replace.
bool is_run_entry(const fs::path& name) {
  static const std::set<std::string> known{"summary.json", "trajectory.csv", "diagnostics.json",
                                           "plots", "cell.json"};
  return known.count(name.string()) > 0;
}

fs::path sibling(const fs::path& dir, const char* what) {
  fs::path name = dir.filename();
  if (name.empty()) name = dir.parent_path().filename();
  return dir.parent_path() / fmt::format(".{}.{}.{}", name.string(), what, ::getpid());
}

void remove_quietly(const fs::path& p) {
  std::error_code ignored;
  fs::remove_all(p, ignored);
}

// Swaps the new folder in. With an earlier run in place, exchange the two atomically and drop
// the old one; where the file system cannot exchange, move the old one aside first.
void swap_in(const fs::path& tmp, const fs::path& dir) {
  if (!fs::exists(fs::symlink_status(dir))) {
    if (::rename(tmp.c_str(), dir.c_str()) != 0) {
      const int err = errno;
      remove_quietly(tmp);
      throw Error(fmt::format("cannot move the run folder into '{}': {}", dir.string(),
                              std::strerror(err)));
    }
    return;
  }
  if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, dir.c_str(), RENAME_EXCHANGE) == 0) {
    remove_quietly(tmp);  // now the earlier run
    return;
  }
  const fs::path old = sibling(dir, "old");
  remove_quietly(old);
  if (::rename(dir.c_str(), old.c_str()) != 0 || ::rename(tmp.c_str(), dir.c_str()) != 0) {
    const int err = errno;
    if (!fs::exists(dir) && fs::exists(old)) ::rename(old.c_str(), dir.c_str());
    remove_quietly(tmp);
    throw Error(
        fmt::format("cannot replace the run folder '{}': {}", dir.string(), std::strerror(err)));
  }
  remove_quietly(old);
}

}  // namespace

FolderLock::FolderLock(const fs::path& given, std::string_view field) {
  const fs::path dir = folder_path(given, field);
  fs::path name = dir.filename();
  if (name.empty()) name = dir.parent_path().filename();
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  ensure_directory(field, parent);
  lock_ = parent / fmt::format(".{}.lock", name.string());
  for (int attempt = 0; attempt < 2; ++attempt) {
    const int fd = ::open(lock_.c_str(), O_CREAT | O_EXCL | O_WRONLY | O_CLOEXEC, 0644);
    if (fd >= 0) {
      const std::string pid = std::to_string(::getpid()) + "\n";
      const bool ok = ::write(fd, pid.data(), pid.size()) == static_cast<ssize_t>(pid.size());
      ::close(fd);
      if (ok) return;
      break;
    }
    if (errno != EEXIST) break;
    // Held: by a live process (refuse), or left by one that died (take it over, once).
    std::ifstream in(lock_);
    long owner = 0;
    in >> owner;
    if (owner > 0 && (::kill(static_cast<pid_t>(owner), 0) == 0 || errno == EPERM)) {
      lock_.clear();
      throw Error(std::string(field), dir.string(),
                  fmt::format("a folder no other run is writing (process {} holds it; its lock "
                              "is {})",
                              owner, (parent / fmt::format(".{}.lock", name.string())).string()));
    }
    std::error_code ignored;
    fs::remove(lock_, ignored);
  }
  const std::string why = std::strerror(errno);
  const fs::path failed = lock_;
  lock_.clear();
  throw Error(std::string(field), dir.string(),
              fmt::format("a folder whose lock file {} can be created ({})", failed.string(), why));
}

FolderLock::~FolderLock() {
  if (lock_.empty()) return;
  std::error_code ignored;
  fs::remove(lock_, ignored);
}

fs::path folder_path(const fs::path& text, std::string_view field) {
  if (text.empty()) throw Error(std::string(field), "", "a folder name");
  fs::path p = text.lexically_normal();
  while (!p.empty() && p.filename().empty() && p.has_relative_path()) p = p.parent_path();
  std::error_code ec;
  const fs::path abs = fs::absolute(p, ec).lexically_normal();
  if (p.empty() || ec || !abs.has_relative_path()) {
    throw Error(std::string(field), text.string(), "a folder below the root");
  }
  // "." and "../.." have no name of their own to put a lock or a temporary folder beside.
  if (p == "." || p.filename() == "..") {
    p = abs;
    while (p.filename().empty() && p.has_relative_path()) p = p.parent_path();
  }
  return p;
}

fs::path run_folder_path(const fs::path& text, std::string_view field) {
  const fs::path p = folder_path(text, field);
  std::error_code ec;
  const fs::path abs = fs::absolute(p, ec).lexically_normal();
  const fs::path cwd = fs::current_path(ec);
  // A folder holding the current directory would be swapped out from under the user's shell.
  if (!ec && std::mismatch(abs.begin(), abs.end(), cwd.begin(), cwd.end()).first == abs.end()) {
    throw Error(std::string(field), text.string(),
                "a folder other than the current directory or one above it (a run replaces its "
                "folder as a whole)");
  }
  return p;
}

void check_plot_possible(const SimulationConfig& c, std::string_view field) {
  if (!gnuplot_available()) {
    throw Error(std::string(field), "gnuplot",
                "gnuplot on PATH to draw the plots (scripts/install-deps.sh installs "
                "gnuplot-nox), or no plots");
  }
  if (c.every == 0) {
    throw Error("every", "0",
                fmt::format("an interval >= 1 with {} (the plots draw the trajectory's rows, and "
                            "every = 0 writes none)",
                            field));
  }
}

void check_run_folder(const fs::path& given, std::string_view field) {
  const fs::path dir = run_folder_path(given, field);
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(dir, ec);
  if (fs::exists(st)) {
    if (!fs::is_directory(st)) {
      throw Error(std::string(field), dir.string(),
                  "a folder for the run's files (this is an existing file)");
    }
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      if (!is_run_entry(e.path().filename())) {
        throw Error(std::string(field), dir.string(),
                    fmt::format("a new folder, or one holding only a run's files (summary.json, "
                                "trajectory.csv, diagnostics.json, plots/); it holds '{}'",
                                e.path().filename().string()));
      }
    }
    if (ec)
      throw Error(std::string(field), dir.string(), "a readable folder (" + ec.message() + ")");
  }
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  ensure_directory(field, parent);
  if (::access(parent.c_str(), W_OK) != 0) {
    throw Error(std::string(field), dir.string(),
                fmt::format("a folder whose parent is writable ({})", std::strerror(errno)));
  }
}

std::vector<fs::path> write_run_folder(const fs::path& given, const RunResult& run,
                                       const RunFolderOptions& options) {
  const fs::path dir = run_folder_path(given, "out");
  check_run_folder(dir, "out");
  const fs::path tmp = sibling(dir, "tmp");
  remove_quietly(tmp);
  ensure_directory("out", tmp);
  std::vector<fs::path> written;
  try {
    write_trajectory_csv(tmp / "trajectory.csv", *run.model, run.simulation);
    written.push_back(dir / "trajectory.csv");
    if (run.stability) {
      write_file_atomic(tmp / "diagnostics.json",
                        diagnostics_json(*run.stability).dump(2) + "\n");  // numbers only
      written.push_back(dir / "diagnostics.json");
    }
    for (const auto& [name, content] : options.extras) {
      if (!is_run_entry(name) || name.find('/') != std::string::npos) {
        throw Error("internal: a run folder cannot hold '" + name + "'");
      }
      write_file_atomic(tmp / name, content);
      written.push_back(dir / name);
    }
    // Paths and commands are bytes, not always UTF-8: invalid sequences become U+FFFD instead
    // of failing the write after the whole run.
    write_file_atomic(
        tmp / "summary.json",
        summary_json(run).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    written.push_back(dir / "summary.json");
  } catch (...) {
    remove_quietly(tmp);
    throw;
  }
  // A plot that fails does not cost the run: its files go in without plots/.
  std::string plot_error;
  if (options.plot) {
    try {
      for (const auto& png : plot_run(tmp, options.plot_options)) {
        written.push_back(dir / fs::relative(png, tmp));
      }
    } catch (const std::exception& e) {
      plot_error = e.what();
      // Name the folder the user knows, not the temporary one that has become it.
      for (auto at = plot_error.find(tmp.string()); at != std::string::npos;
           at = plot_error.find(tmp.string(), at + dir.string().size())) {
        plot_error.replace(at, tmp.string().size(), dir.string());
      }
      remove_quietly(tmp / "plots");
      std::erase_if(written, [&](const fs::path& p) { return p.parent_path() == dir / "plots"; });
    }
  }
  swap_in(tmp, dir);
  if (!plot_error.empty()) {
    throw Error(fmt::format("the run's files were written to {}, but not its plots: {}",
                            dir.string(), plot_error));
  }
  return written;
}

}  // namespace stablerl
