#pragma once
// The gnuplot scripts behind every chart: a run folder's four (queues, delta, tail, drift) and a
// sweep's two per model (cost against load, stability region). Each takes the text it shows as
// data (see gnuplot_script.hpp): its code is the same whatever the titles and labels hold.

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "stablerl/eval/gnuplot_script.hpp"
#include "stablerl/eval/plot.hpp"

namespace stablerl {

/// queues.png from queues.dat (t, mean, min, max, then `paths` replications' paths) over `reps`.
GnuplotScript queues_script(const PlotOptions& o, std::string_view title, std::size_t reps,
                            std::size_t paths);
/// delta.png from delta.dat (t, mean delta_t).
GnuplotScript delta_script(const PlotOptions& o, std::string_view title);
/// tail.png from tail.dat (b, P, CI low, CI high).
GnuplotScript tail_script(const PlotOptions& o, std::string_view title);
/// drift.png from drift.dat (level, drift, standard error).
GnuplotScript drift_script(const PlotOptions& o, std::string_view title);

/// cost-STEM.png from cost-STEM.dat, one index block per series. `stem` is a file name part
/// ([A-Za-z0-9_.-] only, or stablerl::Error).
GnuplotScript cost_chart_script(std::string_view stem, std::string_view title,
                                const std::vector<std::string>& series, bool log_y);
/// region-STEM.png from region-STEM.dat (load, row, verdict code 0/1/2).
GnuplotScript region_chart_script(std::string_view stem, std::string_view title,
                                  const std::vector<std::string>& series);

}  // namespace stablerl
