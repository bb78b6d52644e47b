// Merging a sweep: the cell folders read back (untrusted) into results.csv and results.md, and
// the cost-vs-load and stability-region charts.

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/chart_scripts.hpp"
#include "stablerl/eval/run_files.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/eval/sweep.hpp"

namespace stablerl {
namespace fs = std::filesystem;

namespace {

// What the merge reads of one finished cell.
struct CellFigures {
  CellState state = CellState::kMissing;
  double reps = 0, mean = 0, se = 0, reward = 0, reward_se = 0;
  double slope = NAN, slope_lo = NAN, slope_hi = NAN;
  double samples = 0, decisions_per_second = 0;
  std::string verdict = "-";
};

double number_at(const nlohmann::json& j, std::string_view path, const std::string& source,
                 double fallback) {
  try {
    return json_number(j, path, source);
  } catch (const Error&) {
    return fallback;
  }
}

CellFigures read_cell(const Sweep& sweep, const SweepCell& cell) {
  CellFigures f;
  f.state = cell_state(sweep, cell);
  if (f.state != CellState::kDone) return f;
  const fs::path dir = cell_path(sweep, cell);
  const std::string source = (dir / "summary.json").string();
  const nlohmann::json s = read_json_file(dir / "summary.json");
  f.reps = number_at(s, "results.replications", source, 0);
  f.mean = json_number(s, "results.time_avg_l1.mean", source);
  f.se = json_number(s, "results.time_avg_l1.se", source);
  f.reward = json_number(s, "results.mean_reward.mean", source);
  f.reward_se = json_number(s, "results.mean_reward.se", source);
  f.samples = json_number(s, "results.samples_per_decision", source);
  f.decisions_per_second = number_at(s, "results.decisions_per_second", source, 0);
  try {
    f.verdict = json_string(s, "results.verdict", source);
  } catch (const Error&) {
  }
  std::error_code ec;
  if (fs::exists(dir / "diagnostics.json", ec)) {
    const std::string dsource = (dir / "diagnostics.json").string();
    const nlohmann::json d = read_json_file(dir / "diagnostics.json");
    f.slope = number_at(d, "growth.slope", dsource, NAN);
    const nlohmann::json* ci = nullptr;
    if (d.contains("growth") && d["growth"].contains("slope_ci")) ci = &d["growth"]["slope_ci"];
    if (ci && ci->is_array() && ci->size() == 2 && (*ci)[0].is_number() && (*ci)[1].is_number()) {
      f.slope_lo = (*ci)[0].get<double>();
      f.slope_hi = (*ci)[1].get<double>();
    }
  }
  return f;
}

double half_width(double se, double n) {
  return n >= 2 ? student_t975(static_cast<std::size_t>(n) - 1) * se : 0.0;
}

std::string num(double x) {
  return std::isfinite(x) ? format_double(x) : std::string();
}

std::string axis_value(const SweepCell& c, const std::string& axis) {
  for (const auto& [k, v] : c.axes) {
    if (k == axis) return v;
  }
  return "";
}

// A CSV field, quoted when it holds a comma or a quote (RFC 4180).
std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string out = "\"";
  for (char c : v) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// A model name as a file name.
std::string file_part(std::string s) {
  for (char& c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) c = '_';
  }
  return s;
}

// Whether `axis` moves with the policy axis (its values then add nothing to a series' name).
bool zipped_with_policy(const Sweep& sweep, const std::string& axis) {
  for (const auto& g : sweep.zipped) {
    if (std::count(g.begin(), g.end(), "policy") && std::count(g.begin(), g.end(), axis) &&
        axis != "policy") {
      return true;
    }
  }
  return false;
}

// One point of a chart: a (model, series, load) over its seeds.
struct Point {
  std::vector<double> means, ses, reps;
  std::vector<std::string> verdicts;
};

std::vector<fs::path> charts(const Sweep& sweep, const std::vector<CellFigures>& figures,
                             std::string& markdown) {
  std::vector<fs::path> written;
  const bool has_model = std::count(sweep.axes.begin(), sweep.axes.end(), "model") > 0;
  // model -> series label -> load -> point
  std::map<std::string, std::map<std::string, std::map<double, Point>>> by_model;
  for (std::size_t i = 0; i < sweep.cells.size(); ++i) {
    const SweepCell& c = sweep.cells[i];
    const CellFigures& f = figures[i];
    if (f.state != CellState::kDone) continue;
    const std::string model =
        has_model ? axis_value(c, "model") : parse_component_spec(c.spec.model, "model").name;
    std::string series;
    for (const auto& [k, v] : c.axes) {
      if (k == "model" || k == "load" || k == "seed" || zipped_with_policy(sweep, k)) continue;
      if (!series.empty()) series += ", ";
      series += k == "policy" ? v : fmt::format("{}={}", k, v);
    }
    if (series.empty()) series = c.spec.policy;
    const double load = parse_double("load", axis_value(c, "load"));
    Point& p = by_model[model][series][load];
    p.means.push_back(f.mean);
    p.ses.push_back(f.se);
    p.reps.push_back(f.reps);
    p.verdicts.push_back(f.verdict);
  }
  const fs::path plots = sweep.out / "plots";
  ensure_directory("plots", plots);
  markdown +=
      "\n## Largest load judged stable\n\n| model | series | largest stable load | "
      "first unstable load |\n|---|---|---|---|\n";
  for (const auto& [model_name, series_map] : by_model) {
    const std::string model = file_part(model_name);
    std::string cost_dat, region_dat;
    double lo = INFINITY, hi = 0;
    int row = 0;
    std::vector<std::string> labels;
    for (const auto& [series, points] : series_map) {
      cost_dat += fmt::format("# {}\n", series);
      double stable_until = NAN, first_unstable = NAN;
      bool broken = false;
      for (const auto& [load, p] : points) {
        // Over seeds: the mean of the cells' means, with the across-seed interval; one seed
        // keeps its own interval over replications.
        const double n = static_cast<double>(p.means.size());
        double mean = 0;
        for (double m : p.means) mean += m / n;
        double hw = 0;
        if (p.means.size() >= 2) {
          double ss = 0;
          for (double m : p.means) ss += (m - mean) * (m - mean);
          hw = half_width(std::sqrt(ss / (n - 1) / n), n);
        } else {
          hw = half_width(p.ses[0], p.reps[0]);
        }
        const bool unstable = std::count(p.verdicts.begin(), p.verdicts.end(), "unstable") > 0;
        const bool stable = std::count(p.verdicts.begin(), p.verdicts.end(), "stable") ==
                            static_cast<long>(p.verdicts.size());
        const int code = unstable ? 2 : (stable ? 0 : 1);
        cost_dat += fmt::format("{} {} {}\n", load, mean, hw);
        region_dat += fmt::format("{} {} {}\n", load, row, code);
        lo = std::min(lo, std::max(mean - hw, mean / 10));
        hi = std::max(hi, mean + hw);
        if (stable && !broken) stable_until = load;
        if (!stable) broken = true;
        if (unstable && std::isnan(first_unstable)) first_unstable = load;
      }
      cost_dat += "\n\n";
      labels.push_back(series);
      markdown += fmt::format("| {} | {} | {} | {} |\n", model, series,
                              std::isnan(stable_until) ? "none" : format_double(stable_until),
                              std::isnan(first_unstable) ? "-" : format_double(first_unstable));
      ++row;
    }
    const std::string title_fixed = fmt::format(
        "{} ({} steps x {} replications per cell)", model_name,
        sweep.cells.front().spec.simulation.steps, sweep.cells.front().spec.simulation.reps);
    write_file_atomic(plots / fmt::format("cost-{}.dat", model), cost_dat);
    render_gnuplot(plots, fmt::format("cost-{}.gp", model),
                   cost_chart_script(model, "Mean number of jobs vs load: " + title_fixed, labels,
                                     hi > 50 * std::max(lo, 1e-9)));
    written.push_back(plots / fmt::format("cost-{}.png", model));
    write_file_atomic(plots / fmt::format("region-{}.dat", model), region_dat);
    render_gnuplot(plots, fmt::format("region-{}.gp", model),
                   region_chart_script(model, "Stability region: " + title_fixed, labels));
    written.push_back(plots / fmt::format("region-{}.png", model));
  }
  return written;
}

}  // namespace

MergeReport merge_sweep(const Sweep& sweep, bool plot) {
  MergeReport report;
  std::vector<CellFigures> figures;
  for (const auto& c : sweep.cells) figures.push_back(read_cell(sweep, c));
  std::string csv = "index,key";
  for (const auto& a : sweep.axes) csv += fmt::format(",{}", a);
  csv +=
      ",status,replications,mean_jobs,mean_jobs_lo,mean_jobs_hi,mean_reward,mean_reward_se,"
      "verdict,slope,slope_lo,slope_hi,samples_per_decision\n";
  std::string md = fmt::format("# Sweep {}\n\n{}{}| cell |", sweep.name, sweep.description,
                               sweep.description.empty() ? "" : "\n\n");
  for (const auto& a : sweep.axes) md += fmt::format(" {} |", a);
  md +=
      " status | mean jobs (95% CI) | verdict | slope of norm per step | samples/decision | "
      "ms/decision |\n|---|";
  for (std::size_t i = 0; i < sweep.axes.size(); ++i) md += "---|";
  md += "---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < sweep.cells.size(); ++i) {
    const SweepCell& c = sweep.cells[i];
    const CellFigures& f = figures[i];
    report.done += f.state == CellState::kDone;
    report.failed += f.state == CellState::kFailed;
    report.missing += f.state == CellState::kMissing || f.state == CellState::kInterrupted;
    const bool done = f.state == CellState::kDone;
    const double hw = half_width(f.se, f.reps);
    csv += fmt::format("{},{}", c.index, c.key);
    for (const auto& [k, v] : c.axes) csv += fmt::format(",{}", csv_field(v));
    csv += fmt::format(",{}", to_string(f.state));
    if (done) {
      csv += fmt::format(",{},{},{},{},{},{},{},{},{},{},{}\n", num(f.reps), num(f.mean),
                         num(f.mean - hw), num(f.mean + hw), num(f.reward), num(f.reward_se),
                         f.verdict, num(f.slope), num(f.slope_lo), num(f.slope_hi), num(f.samples));
    } else {
      csv += ",,,,,,,,,,,\n";
    }
    md += fmt::format("| {} |", c.index);
    for (const auto& [k, v] : c.axes) md += fmt::format(" {} |", v);
    if (done) {
      md += fmt::format(" done | {:.4g} [{:.4g}, {:.4g}] | {} | {:.3g} | {:.4g} | {:.3g} |\n",
                        f.mean, f.mean - hw, f.mean + hw, f.verdict, f.slope, f.samples,
                        f.decisions_per_second > 0 ? 1e3 / f.decisions_per_second : 0.0);
    } else {
      md += fmt::format(" {} | | | | | |\n", to_string(f.state));
    }
  }
  if (plot && std::count(sweep.axes.begin(), sweep.axes.end(), "load") > 0 && report.done > 0) {
    report.written = charts(sweep, figures, md);
  }
  write_file_atomic(sweep.out / "results.csv", csv);
  write_file_atomic(sweep.out / "results.md", md);
  report.written.insert(report.written.begin(),
                        {sweep.out / "results.csv", sweep.out / "results.md"});
  report.markdown = md;
  return report;
}

}  // namespace stablerl
