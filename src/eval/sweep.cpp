#include "stablerl/eval/sweep.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "settings.hpp"
#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/interrupted.hpp"
#include "stablerl/core/rng.hpp"
#include "stablerl/core/version.hpp"
#include "stablerl/eval/experiment.hpp"
#include "stablerl/eval/run_files.hpp"
#include "stablerl/eval/run_folder.hpp"

namespace stablerl {
namespace fs = std::filesystem;
using detail::Settings;
using detail::where;

namespace {

// FNV-1a over the text, mixed once more by SplitMix64: 16 hex digits that name a cell.
std::string hash_key(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ULL;
  return fmt::format("{:016x}", splitmix64(h));
}

struct Axis {
  std::string key;
  std::vector<std::string> values;
  std::int64_t line = 0;
};

std::vector<Axis> read_axes(const fs::path& file, const toml::table& table) {
  std::vector<Axis> axes;
  for (const auto& [k, v] : table) {
    Axis a;
    a.key = detail::normalised(std::string(k.str()));
    a.line = v.source().begin.line;
    const toml::array* arr = v.as_array();
    if (!arr || arr->empty()) {
      throw Error(fmt::format("{}: axis '{}' must be a non-empty array of values",
                              where(file, a.line), a.key));
    }
    if (a.key == "out" || a.key == "quiet" || a.key == "plot") {
      throw Error(fmt::format("{}: '{}' cannot be an axis", where(file, a.line), a.key));
    }
    for (const auto& item : *arr) a.values.push_back(detail::value_text(file, a.key, item));
    axes.push_back(std::move(a));
  }
  return axes;
}

// The product's dimensions: each zip group moves together, every other axis on its own.
std::vector<std::vector<std::size_t>> dimensions(const fs::path& file,
                                                 const std::vector<Axis>& axes,
                                                 const toml::node* zip) {
  std::vector<std::vector<std::size_t>> dims;
  std::vector<bool> zipped(axes.size(), false);
  if (zip) {
    const toml::array* groups = zip->as_array();
    const std::int64_t line = zip->source().begin.line;
    if (!groups)
      throw Error(
          fmt::format("{}: 'zip' must be an array of arrays of axis names", where(file, line)));
    for (const auto& g : *groups) {
      const toml::array* names = g.as_array();
      if (!names || names->size() < 2) {
        throw Error(
            fmt::format("{}: each zip group lists at least two axis names", where(file, line)));
      }
      std::vector<std::size_t> dim;
      for (const auto& n : *names) {
        const std::string name = detail::normalised(n.value_or(std::string()));
        std::size_t found = axes.size();
        for (std::size_t i = 0; i < axes.size(); ++i) found = axes[i].key == name ? i : found;
        if (found == axes.size() || zipped[found]) {
          throw Error(fmt::format("{}: zip names '{}', which is not an axis (or is zipped twice)",
                                  where(file, line), name));
        }
        if (axes[found].values.size() != axes[dim.empty() ? found : dim[0]].values.size()) {
          throw Error(fmt::format("{}: zipped axes need equal lengths ('{}' has {})",
                                  where(file, line), name, axes[found].values.size()));
        }
        zipped[found] = true;
        dim.push_back(found);
      }
      dims.push_back(std::move(dim));
    }
  }
  std::vector<std::vector<std::size_t>> all;
  // Unzipped axes in the file's order, then the zip groups; the first dimension varies slowest.
  for (std::size_t i = 0; i < axes.size(); ++i) {
    if (!zipped[i]) all.push_back({i});
  }
  all.insert(all.end(), dims.begin(), dims.end());
  // A value (a tuple of values, for a zip group) listed twice would give the same cells twice.
  for (const auto& dim : all) {
    std::set<std::vector<std::string>> seen;
    for (std::size_t i = 0; i < axes[dim[0]].values.size(); ++i) {
      std::vector<std::string> tuple;
      for (std::size_t a : dim) tuple.push_back(axes[a].values[i]);
      if (!seen.insert(tuple).second) {
        throw Error(fmt::format("{}: axis '{}' lists '{}' twice", where(file, axes[dim[0]].line),
                                axes[dim[0]].key, axes[dim[0]].values[i]));
      }
    }
  }
  return all;
}

}  // namespace

std::string Sweep::fingerprint() const {
  std::string all;
  for (const auto& c : cells) all += c.key + "\n";
  return hash_key(all);
}

double Sweep::estimated_samples() const {
  double total = 0;
  for (const auto& c : cells) total += c.estimate.samples_per_decision * c.estimate.decisions;
  return total;
}

Sweep load_sweep(const fs::path& file, const std::string& out_override) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) {
    throw Error("sweep file", file.string(), "a TOML file (this is a directory)");
  }
  toml::table doc;
  try {
    doc = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    if (!std::ifstream(file)) throw Error("sweep file", file.string(), "a readable TOML file");
    throw Error(fmt::format("{}: {}", where(file, e.source().begin.line), e.description()));
  }
  Sweep sw;
  sw.file = file;
  std::string out = out_override;
  Settings base;
  std::vector<Axis> axes;
  const toml::node* zip = nullptr;
  for (const auto& [k, v] : doc) {
    const std::string key(k.str());
    const std::int64_t line = v.source().begin.line;
    if (key == "name" || key == "description" || key == "out") {
      if (!v.is_string())
        throw Error(fmt::format("{}: '{}' must be a string", where(file, line), key));
      if (key == "name") sw.name = v.as_string()->get();
      if (key == "description") sw.description = v.as_string()->get();
      if (key == "out" && out.empty()) out = v.as_string()->get();
    } else if (key == "plot") {
      if (!v.is_boolean())
        throw Error(fmt::format("{}: 'plot' must be true or false", where(file, line)));
      sw.plot = v.as_boolean()->get();
    } else if (key == "base") {
      if (!v.is_table()) throw Error(fmt::format("{}: 'base' must be a table", where(file, line)));
      detail::read_settings(file, *v.as_table(), true, base, "[base]");
    } else if (key == "axes") {
      if (!v.is_table()) throw Error(fmt::format("{}: 'axes' must be a table", where(file, line)));
      axes = read_axes(file, *v.as_table());
    } else if (key == "zip") {
      zip = &v;
    } else {
      throw Error(fmt::format(
          "{}: unknown key '{}'; allowed: name, description, out, plot, base, axes, zip",
          where(file, line), key));
    }
  }
  if (sw.name.empty()) sw.name = file.stem().string();
  sw.out = out.empty() ? fs::path("out") / "sweeps" / file.stem() : fs::path(out);
  for (const auto& a : axes) sw.axes.push_back(a.key);
  const auto dims = dimensions(file, axes, zip);
  for (const auto& d : dims) {
    if (d.size() < 2) continue;
    std::vector<std::string> group;
    for (std::size_t a : d) group.push_back(axes[a].key);
    sw.zipped.push_back(std::move(group));
  }
  std::size_t total = 1;
  for (const auto& d : dims) {
    total *= axes[d[0]].values.size();
    if (total > 1000000)
      throw Error("axes", std::to_string(total) + "+ cells", "at most 1e6 cells");
  }
  std::set<std::string> used_base;
  std::map<std::string, std::size_t> keys;
  for (std::size_t index = 0; index < total; ++index) {
    // Mixed radix over the dimensions, the last varying fastest.
    std::vector<std::size_t> pick(axes.size(), 0);
    std::size_t rest = index;
    for (std::size_t d = dims.size(); d-- > 0;) {
      const std::size_t n = axes[dims[d][0]].values.size();
      for (std::size_t a : dims[d]) pick[a] = rest % n;
      rest /= n;
    }
    SweepCell cell;
    cell.index = index;
    Settings settings = base;
    for (std::size_t a = 0; a < axes.size(); ++a) {
      const std::string& value = axes[a].values[pick[a]];
      cell.axes.push_back({axes[a].key, value});
      settings[axes[a].key] = {value, axes[a].line, false};
    }
    std::string label;
    for (const auto& [k, v] : cell.axes) {
      label += fmt::format("{}{}={}", label.empty() ? "" : ", ", k, v);
    }
    const std::string name = fmt::format("cell {} ({})", index, label);
    detail::Classified c = [&] {
      try {
        return detail::classify(file, name, settings);
      } catch (const Error& e) {
        if (std::string(e.what()).rfind(file.string(), 0) == 0) throw;
        throw Error(fmt::format("{}: {}: {}", file.string(), name, e.what()));
      }
    }();
    for (const auto& k : c.used) {
      if (base.count(k)) used_base.insert(k);
    }
    cell.spec = std::move(c.spec);
    cell.spec.command = fmt::format("stablerl sweep {} --cell {}", file.string(), index);
    try {
      cell.estimate = estimate_run(cell.spec);
    } catch (const Error& e) {
      throw Error(fmt::format("{}: {}: {}", file.string(), name, e.what()));
    }
    cell.key = hash_key(cell.estimate.fingerprint);
    if (auto [it, fresh] = keys.try_emplace(cell.key, index); !fresh) {
      throw Error(
          fmt::format("{}: cells {} and {} are the same run (an axis that neither's model "
                      "nor policy distinguishes?)",
                      file.string(), it->second, index));
    }
    sw.cells.push_back(std::move(cell));
  }
  for (const auto& [key, s] : base) {
    if (!used_base.count(key)) {
      throw Error(
          fmt::format("{}: unknown key '{}' in [base]: no cell's model, policy or settings "
                      "take it",
                      where(file, s.line), key));
    }
  }
  return sw;
}

std::string to_string(CellState state) {
  switch (state) {
    case CellState::kMissing:
      return "missing";
    case CellState::kDone:
      return "done";
    case CellState::kInterrupted:
      return "interrupted";
    case CellState::kFailed:
      return "failed";
  }
  return "";
}

fs::path cell_path(const Sweep& sweep, const SweepCell& cell) {
  return sweep.out / "cells" / cell.key;
}

CellState cell_state(const Sweep& sweep, const SweepCell& cell) {
  const fs::path dir = cell_path(sweep, cell);
  std::error_code ec;
  if (fs::exists(dir / "summary.json", ec)) {
    try {
      const nlohmann::json j = read_json_file(dir / "summary.json");
      const bool interrupted = j.contains("interrupted") && j["interrupted"].is_boolean() &&
                               j["interrupted"].get<bool>();
      return interrupted ? CellState::kInterrupted : CellState::kDone;
    } catch (const Error&) {
      return CellState::kInterrupted;  // unreadable: run it again
    }
  }
  fs::path failed = dir;
  failed += ".failed";
  if (fs::exists(failed, ec)) return CellState::kFailed;
  return CellState::kMissing;
}

CellOutcome run_into_folder(const RunSpec& spec, const fs::path& dir,
                            const std::vector<std::pair<std::string, std::string>>& extras,
                            bool plot, const RunControl& control) {
  CellOutcome out;
  const auto start = std::chrono::steady_clock::now();
  std::shared_ptr<RunResult> result;
  try {
    result = std::make_shared<RunResult>(prepare_run(spec, {}, control.stop));  // bad input throws
  } catch (const Interrupted&) {
    // Stopped while the policy trained (policy-search): nothing ran, nothing is written, and
    // the cell runs again next time.
    out.state = CellState::kInterrupted;
    return out;
  }
  try {
    simulate_run(*result, control);
  } catch (const Error& e) {
    out.state = CellState::kFailed;
    out.error = e.what();
    return out;
  } catch (const std::bad_alloc&) {
    out.state = CellState::kFailed;
    out.error = "memory: an allocation failed";
    return out;
  }
  RunFolderOptions options;
  options.plot = plot && !result->simulation.interrupted;
  options.extras = extras;
  write_run_folder(dir, *result, options);
  out.state = result->simulation.interrupted ? CellState::kInterrupted : CellState::kDone;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.result = std::move(result);
  return out;
}

CellOutcome run_cell(const Sweep& sweep, const SweepCell& cell, const RunControl& control,
                     int threads) {
  RunSpec spec = cell.spec;
  if (threads > 0) spec.simulation.threads = threads;
  nlohmann::json meta;
  meta["index"] = cell.index;
  meta["key"] = cell.key;
  meta["sweep"] = sweep.name;
  nlohmann::json axes = nlohmann::json::object();
  for (const auto& [k, v] : cell.axes) axes[k] = v;
  meta["axes"] = axes;
  meta["fingerprint"] = cell.estimate.fingerprint;
  const fs::path dir = cell_path(sweep, cell);
  fs::path failed = dir;
  failed += ".failed";
  CellOutcome out;
  try {
    out = run_into_folder(spec, dir, {{"cell.json", meta.dump(2) + "\n"}}, false, control);
  } catch (const Error& e) {
    out.state = CellState::kFailed;
    out.error = e.what();
  }
  std::error_code ec;
  if (out.state == CellState::kFailed) {
    write_file_atomic(failed, out.error + "\n");
  } else {
    fs::remove(failed, ec);
  }
  return out;
}

void check_sweep_folder(const Sweep& sweep, bool merging, bool force) {
  const fs::path manifest = sweep.out / "sweep.json";
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(sweep.out, ec);
  if (!fs::exists(st)) {
    if (merging) {
      throw Error("out", sweep.out.string(),
                  "the folder this sweep ran into (it does not exist; run the sweep first)");
    }
    fs::path parent = sweep.out.parent_path();
    while (!parent.empty() && !fs::exists(parent, ec)) parent = parent.parent_path();
    if (::access(parent.empty() ? "." : parent.c_str(), W_OK) != 0) {
      throw Error("out", sweep.out.string(),
                  fmt::format("a folder that can be created ({} is not writable)",
                              parent.empty() ? std::string(".") : parent.string()));
    }
    return;
  }
  if (fs::is_directory(st) && ::access(sweep.out.c_str(), W_OK) != 0) {
    throw Error("out", sweep.out.string(), "a writable folder");
  }
  if (!fs::is_directory(st)) {
    throw Error("out", sweep.out.string(), "a folder for the sweep's files (this is a file)");
  }
  // A sweep folder holds only what a sweep writes: results.md beside no sweep.json, or any
  // foreign entry, is the user's, and the merge would overwrite it.
  static const std::set<std::string> known{"sweep.json", "cells", "results.csv", "results.md",
                                           "plots"};
  bool any = false;
  for (const auto& e : fs::directory_iterator(sweep.out, ec)) {
    any = true;
    const std::string name = e.path().filename().string();
    if (!known.count(name)) {
      throw Error("out", sweep.out.string(),
                  fmt::format("a new folder, or one holding only a sweep's files (sweep.json, "
                              "cells/, results.csv, results.md, plots/); it holds '{}'",
                              name));
    }
    const fs::file_status es = e.symlink_status(ec);
    const bool folder = name == "cells" || name == "plots";
    if (folder ? !fs::is_directory(es) : !fs::is_regular_file(es)) {
      throw Error("out", sweep.out.string(),
                  fmt::format("a sweep folder whose '{}' is a {}", name,
                              folder ? "folder" : "regular file"));
    }
  }
  if (ec) throw Error("out", sweep.out.string(), "a readable folder (" + ec.message() + ")");
  if (any && !fs::exists(manifest, ec)) {
    throw Error("out", sweep.out.string(),
                "a new folder, or one a sweep wrote (it holds files but no sweep.json)");
  }
  if (merging && !any) {
    throw Error("out", sweep.out.string(),
                "the folder this sweep ran into (it is empty; run the sweep first)");
  }
  if (!any || force) return;
  std::string recorded;
  try {
    const nlohmann::json j = read_json_file(manifest);
    recorded = j.contains("fingerprint") && j["fingerprint"].is_string()
                   ? j["fingerprint"].get<std::string>()
                   : "";
  } catch (const Error&) {
  }
  if (recorded != sweep.fingerprint()) {
    throw Error("out", sweep.out.string(),
                fmt::format("the folder of this sweep; it holds another sweep's cells ({}), "
                            "so results would mix: use another --out, or --force to {} this "
                            "sweep's cells beside them",
                            manifest.string(), merging ? "merge" : "add"));
  }
}

void prepare_sweep_folder(const Sweep& sweep, bool force) {
  check_sweep_folder(sweep, false, force);
  ensure_directory("out", sweep.out / "cells");
  const fs::path manifest = sweep.out / "sweep.json";
  std::error_code ec;
  nlohmann::json j;
  j["name"] = sweep.name;
  j["file"] = sweep.file.string();
  j["version"] = version();
  j["fingerprint"] = sweep.fingerprint();
  j["axes"] = sweep.axes;
  j["cells"] = sweep.cells.size();
  write_file_atomic(manifest,
                    j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  // Temporary folders of runs killed mid-write (.KEY.tmp.PID) whose process is gone.
  for (const auto& e : fs::directory_iterator(sweep.out / "cells", ec)) {
    const std::string n = e.path().filename().string();
    const auto at = n.rfind(".tmp.");
    if (n.empty() || n[0] != '.' || at == std::string::npos) continue;
    const long pid = std::strtol(n.c_str() + at + 5, nullptr, 10);
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno != EPERM) {
      fs::remove_all(e.path(), ec);
    }
  }
}

void run_cells(const Sweep& sweep, const NextCell& next, const SweepRunOptions& options,
               const RunControl& control,
               const std::function<void(const SweepCell&, const CellOutcome&)>& after) {
  auto worker = [&] {
    while (!(control.stop && control.stop->load())) {
      const std::optional<std::size_t> i = next();
      if (!i || *i >= sweep.cells.size()) return;
      const SweepCell& cell = sweep.cells[*i];
      const CellState state = cell_state(sweep, cell);
      if (state == CellState::kDone || (state == CellState::kFailed && !options.retry_failed)) {
        continue;
      }
      const CellOutcome out = run_cell(sweep, cell, control, options.cell_threads);
      if (after) after(cell, out);
    }
  };
  const int workers = std::max(1, options.workers);
  if (workers == 1) {
    worker();
    return;
  }
  tbb::parallel_for(0, workers, [&](int) { worker(); });
}

std::vector<std::string> cell_commands(const Sweep& sweep) {
  std::vector<std::string> out;
  for (const auto& c : sweep.cells) {
    out.push_back(fmt::format("stablerl sweep {} --out {} --cell {}",
                              quote_argument(sweep.file.string()),
                              quote_argument(sweep.out.string()), c.index));
  }
  return out;
}

NextCell local_cells(std::size_t n) {
  auto counter = std::make_shared<std::atomic<std::size_t>>(0);
  return [counter, n]() -> std::optional<std::size_t> {
    const std::size_t i = counter->fetch_add(1);
    if (i >= n) return std::nullopt;
    return i;
  };
}

}  // namespace stablerl
