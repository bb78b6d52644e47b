#pragma once
// Gnuplot scripts whose code never holds text from a file or a user. Gnuplot substitutes
// backquoted commands and @macros while it parses a script, inside double-quoted strings too,
// so no escaping of names can be trusted; instead every name, title and label travels as the
// script's arguments (`gnuplot -c FILE ARG1 ... ARG9`), which gnuplot binds to string variables
// and never parses.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace stablerl {

/// A gnuplot script: its code (only this library's text and numbers) and the strings it shows,
/// read by the code as ARG1, ARG2, ... (at most 9, gnuplot's limit).
struct GnuplotScript {
  std::string code;
  std::vector<std::string> args;
};

/// Text as a chart shows it: control characters (newlines, escapes, NUL) become '?', and it is
/// cut at `max_bytes` on a UTF-8 character boundary so that every argument fits one argv entry.
std::string plot_label(std::string_view text, std::size_t max_bytes = 160);

/// Gnuplot code defining `label(s, i)`: the i-th (from 1) of the tab-separated labels in s. A
/// chart with any number of series passes them all as one argument (plot_label removed tabs).
std::string_view gnuplot_label_function();

/// Labels joined by tabs for label(s, i), each through plot_label.
std::string join_plot_labels(const std::vector<std::string>& labels);

/// Writes `script`'s code to folder/file_name and runs `gnuplot -c file_name ARGS...` in
/// `folder`, without a shell; throws stablerl::Error with gnuplot's output on failure.
void render_gnuplot(const std::filesystem::path& folder, const std::string& file_name,
                    const GnuplotScript& script);

/// Whether gnuplot can be started (found on PATH); checked before a run that will plot.
bool gnuplot_available();

}  // namespace stablerl
