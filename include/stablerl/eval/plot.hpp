#pragma once
// Plots of a run folder (summary.json, trajectory.csv, diagnostics.json) rendered as PNG files
// by gnuplot (pngcairo): queue lengths over time, delta_t for adaptive runs, the tail curve and
// the drift-by-level curve. The data and gnuplot scripts are kept in DIR/plots beside the PNGs,
// so a figure can be restyled without rerunning the simulation.

#include <filesystem>
#include <string>
#include <vector>

namespace stablerl {

struct PlotOptions {
  int width = 900;   ///< pixels, in [200, 4000]
  int height = 560;  ///< pixels, in [150, 4000]
  void validate() const;
};

/// Renders every plot the folder's files allow; returns the PNG paths. Throws stablerl::Error
/// when the folder lacks summary.json or trajectory.csv, or gnuplot is missing or fails.
std::vector<std::filesystem::path> plot_run(const std::filesystem::path& dir,
                                            const PlotOptions& options = {});

}  // namespace stablerl
