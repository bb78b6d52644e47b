#include "stablerl/eval/chart_scripts.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "stablerl/core/error.hpp"

namespace stablerl {

namespace {

// The title is ARG1 in every script.
std::string header(int width, int height, std::string_view png) {
  return fmt::format(
      "# gnuplot -c THIS_FILE TITLE [LABELS]: the text shown is passed as arguments, never "
      "written here\nset terminal pngcairo size {},{} enhanced font 'sans,10'\n"
      "set output '{}'\nset title ARG1 noenhanced\nset grid\n",
      width, height, png);
}

std::string checked_stem(std::string_view stem) {
  const bool ok = !stem.empty() && std::all_of(stem.begin(), stem.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-' || c == '.';
  });
  if (!ok) throw Error("chart file name", std::string(stem), "letters, digits, '_', '-', '.'");
  return std::string(stem);
}

}  // namespace

GnuplotScript queues_script(const PlotOptions& o, std::string_view title, std::size_t reps,
                            std::size_t paths) {
  std::string gp = header(o.width, o.height, "queues.png");
  gp +=
      "set key top left box opaque\nset xlabel 'time step t (slots)'\n"
      "set ylabel '||q(t)||_1 (jobs)' noenhanced\n";
  gp += fmt::format(
      "plot 'queues.dat' using 1:3:4 with filledcurves lc rgb '#c6dbef' title "
      "'min..max over {} replications', '' using 1:2 with lines lw 2 lc rgb "
      "'#08519c' title 'mean over replications'",
      reps);
  for (std::size_t r = 0; r < std::min(paths, reps); ++r) {
    gp += fmt::format(", '' using 1:{} with lines lw 0.7 title 'replication {}'", 5 + r, r);
  }
  gp += "\n";
  return {gp, {plot_label(title)}};
}

GnuplotScript delta_script(const PlotOptions& o, std::string_view title) {
  std::string gp = header(o.width, o.height, "delta.png");
  gp +=
      "set key top left box opaque\nset xlabel 'time step t (slots)'\n"
      "set ylabel 'delta_t (mean over replications)' noenhanced\nset logscale y\n"
      "plot 'delta.dat' using 1:2 with steps lw 2 title 'delta_t (halved when "
      "||s_t|| >= ln^2 t)' noenhanced\n";
  return {gp, {plot_label(title)}};
}

GnuplotScript tail_script(const PlotOptions& o, std::string_view title) {
  std::string gp = header(o.width, o.height, "tail.png");
  gp +=
      "set key top left box opaque\nset xlabel 'level b (norm of the state)'\n"
      "set ylabel 'P(||s_t|| > b)' noenhanced\nset logscale y\n"
      "plot 'tail.dat' using 1:2:3:4 with yerrorlines lw 2 pt 7 title 'estimate with 95% CI "
      "across replications'\n";
  return {gp, {plot_label(title)}};
}

GnuplotScript drift_script(const PlotOptions& o, std::string_view title) {
  std::string gp = header(o.width, o.height, "drift.png");
  gp +=
      "set key top left box opaque\nset xlabel 'Lyapunov level L(s_t)' noenhanced\n"
      "set ylabel 'E[L(s_{t+1}) - L(s_t) | level] (per step)' noenhanced\n"
      "set xzeroaxis lw 1.5\n"
      "plot 'drift.dat' using 1:2:3 with yerrorlines lw 2 pt 7 title 'mean drift +- 1 "
      "standard error'\n";
  return {gp, {plot_label(title)}};
}

GnuplotScript cost_chart_script(std::string_view stem, std::string_view title,
                                const std::vector<std::string>& series, bool log_y) {
  const std::string s = checked_stem(stem);
  std::string gp = header(900, 560, "cost-" + s + ".png");
  gp += gnuplot_label_function();
  gp += fmt::format(
      "set key top left box opaque noenhanced\nset xlabel 'load (largest station load)'\n"
      "set ylabel 'time-average sum_k q_k (95% CI across seeds)' noenhanced\n{}"
      "plot for [i=1:{}] 'cost-{}.dat' index (i - 1) using 1:2:3 with yerrorlines lw 2 "
      "title label(ARG2, i)\n",
      log_y ? "set logscale y\n" : "", series.size(), s);
  return {gp, {plot_label(title), join_plot_labels(series)}};
}

GnuplotScript region_chart_script(std::string_view stem, std::string_view title,
                                  const std::vector<std::string>& series) {
  const std::string s = checked_stem(stem);
  const std::size_t rows = series.size();
  std::string gp = header(900, static_cast<int>(std::min<std::size_t>(200 + 45 * rows, 4000)),
                          "region-" + s + ".png");
  gp += gnuplot_label_function();
  gp += fmt::format(
      "set key outside bottom center horizontal noenhanced\n"
      "set xlabel 'load (largest station load)'\nset ytics () noenhanced\n"
      "set for [i=1:{0}] ytics add (label(ARG2, i) i - 1)\nset yrange [-0.5:{1}]\n"
      "set offsets 0.02, 0.02, 0, 0\n"
      "plot 'region-{2}.dat' using 1:($3 == 0 ? $2 : 1/0) with points pt 7 ps 2 lc rgb "
      "'#1a9850' title 'stable', '' using 1:($3 == 1 ? $2 : 1/0) with points pt 6 ps 2 lc rgb "
      "'#888888' title 'inconclusive', '' using 1:($3 == 2 ? $2 : 1/0) with points pt 2 ps 2 "
      "lc rgb '#d73027' title 'unstable'\n",
      rows, static_cast<double>(rows) - 0.5, s);
  return {gp, {plot_label(title), join_plot_labels(series)}};
}

}  // namespace stablerl
