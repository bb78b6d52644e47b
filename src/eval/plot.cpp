#include "stablerl/eval/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include <nlohmann/json.hpp>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/eval/chart_scripts.hpp"
#include "stablerl/eval/run_files.hpp"

namespace stablerl {

void PlotOptions::validate() const {
  if (width < 200 || width > 4000) throw Error("width", std::to_string(width), "200..4000 pixels");
  if (height < 150 || height > 4000) {
    throw Error("height", std::to_string(height), "150..4000 pixels");
  }
}

namespace {

namespace fs = std::filesystem;

struct Series {
  std::vector<double> t, mean, lo, hi, delta;
  std::vector<std::vector<double>> paths;  // first few replications
};

Series read_trajectory(const fs::path& p, std::size_t max_paths) {
  const TrajectoryTable tt = read_trajectory_csv(p);
  struct Acc {
    double sum = 0, lo = INFINITY, hi = -INFINITY, n = 0, delta = 0;
    std::vector<double> paths;
  };
  std::map<std::uint64_t, Acc> by_t;
  const bool has_delta = tt.delta_column < tt.columns.size();
  for (std::size_t row = 0; row < tt.t.size(); ++row) {
    Acc& a = by_t[tt.t[row]];
    const double l1 = tt.l1[row];
    a.sum += l1;
    a.lo = std::min(a.lo, l1);
    a.hi = std::max(a.hi, l1);
    a.n += 1;
    if (has_delta) a.delta += tt.delta[row];
    if (tt.rep[row] < max_paths) {  // rep is checked to be an index in [0, 2^31)
      a.paths.resize(max_paths, NAN);
      a.paths[tt.rep[row]] = l1;
    }
  }
  Series s;
  s.paths.resize(max_paths);
  for (auto& [t, a] : by_t) {
    s.t.push_back(static_cast<double>(t));
    s.mean.push_back(a.sum / a.n);
    s.lo.push_back(a.lo);
    s.hi.push_back(a.hi);
    if (has_delta) s.delta.push_back(a.delta / a.n);
    a.paths.resize(max_paths, NAN);
    for (std::size_t r = 0; r < max_paths; ++r) s.paths[r].push_back(a.paths[r]);
  }
  if (s.t.empty()) throw Error("plot: " + p.string() + " has no rows (run with --every >= 1)");
  return s;
}

}  // namespace

std::vector<fs::path> plot_run(const fs::path& dir, const PlotOptions& o) {
  o.validate();
  const std::string summary_file = (dir / "summary.json").string();
  const nlohmann::json summary = read_json_file(dir / "summary.json");
  const fs::path plots = dir / "plots";
  ensure_directory("plot folder", plots);
  std::string label = json_string(summary, "policy.name", summary_file);
  for (const char* k : {"C", "H", "tau", "eps", "oracle", "schedule"}) {
    const std::string key = std::string("policy.params.") + k;
    if (summary.contains("policy") && summary["policy"].contains("params") &&
        summary["policy"]["params"].contains(k)) {
      label += fmt::format(" {}={}", k, json_string(summary, key, summary_file));
    }
  }
  std::string model = json_string(summary, "model.name", summary_file);
  if (summary.contains("model") && summary["model"].contains("params") &&
      summary["model"]["params"].contains("lambda")) {
    model += fmt::format(" lambda=({}) mu=({})",
                         json_string(summary, "model.params.lambda", summary_file),
                         json_string(summary, "model.params.mu", summary_file));
  }
  std::vector<fs::path> out;

  const std::size_t max_paths = 3;
  Series s = read_trajectory(dir / "trajectory.csv", max_paths);
  {
    std::string dat;
    for (std::size_t i = 0; i < s.t.size(); ++i) {
      dat += fmt::format("{} {} {} {}", s.t[i], s.mean[i], s.lo[i], s.hi[i]);
      for (const auto& p : s.paths) dat += std::isnan(p[i]) ? " NaN" : fmt::format(" {}", p[i]);
      dat += '\n';
    }
    write_file_atomic(plots / "queues.dat", dat);
    const double reps_number = json_number(summary, "simulation.reps", summary_file);
    const std::size_t reps =
        reps_number >= 1 && reps_number < 1e12 ? static_cast<std::size_t>(reps_number) : 1;
    render_gnuplot(plots, "queues.gp",
                   queues_script(o, fmt::format("Total queue length: {} on {}", label, model), reps,
                                 max_paths));
    out.push_back(plots / "queues.png");
  }
  if (!s.delta.empty()) {
    std::string dat;
    for (std::size_t i = 0; i < s.t.size(); ++i) dat += fmt::format("{} {}\n", s.t[i], s.delta[i]);
    write_file_atomic(plots / "delta.dat", dat);
    render_gnuplot(plots, "delta.gp",
                   delta_script(o, fmt::format("Adaptive delta_t: {} on {}", label, model)));
    out.push_back(plots / "delta.png");
  }
  if (fs::exists(dir / "diagnostics.json")) {
    const std::string diag_file = (dir / "diagnostics.json").string();
    const nlohmann::json d = read_json_file(dir / "diagnostics.json");
    std::string tail;
    for (const auto& t : json_array(d, "tail", diag_file)) {
      const double p = json_number(t, "p", diag_file + " tail");
      if (p <= 0) continue;  // log scale
      const nlohmann::json& ci = json_array(t, "ci", diag_file + " tail");
      if (ci.size() != 2 || !ci[0].is_number() || !ci[1].is_number()) {
        throw Error(diag_file + ": a tail entry's 'ci' is not two numbers");
      }
      tail += fmt::format("{} {} {} {}\n", json_number(t, "b", diag_file + " tail"), p,
                          std::max(1e-300, ci[0].get<double>()), ci[1].get<double>());
    }
    if (!tail.empty()) {
      write_file_atomic(plots / "tail.dat", tail);
      render_gnuplot(
          plots, "tail.gp",
          tail_script(o, fmt::format("Tail over the second half: {} on {}", label, model)));
      out.push_back(plots / "tail.png");
    }
    std::string drift;
    for (const auto& b : json_array(d, "drift", diag_file)) {
      const double se =
          b.is_object() && b.contains("se") && b["se"].is_number() ? b["se"].get<double>() : 0.0;
      drift += fmt::format("{} {} {}\n", json_number(b, "mean_level", diag_file + " drift"),
                           json_number(b, "drift", diag_file + " drift"), se);
    }
    if (!drift.empty()) {
      write_file_atomic(plots / "drift.dat", drift);
      render_gnuplot(plots, "drift.gp",
                     drift_script(o, fmt::format("Drift of L by level: {} on {}", label, model)));
      out.push_back(plots / "drift.png");
    }
  }
  return out;
}

}  // namespace stablerl
