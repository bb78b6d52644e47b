// libFuzzer target for the chart script writers: whatever the titles and labels hold (bytes
// split at NUL: a title, then series labels), each script's code is byte for byte the code
// written for empty text, so no input can reach gnuplot's parser; the arguments carry no
// control character, and the series argument splits at tabs into exactly one field per label.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/chart_scripts.hpp"

namespace {

void check_args(const stablerl::GnuplotScript& s, std::size_t labels) {
  for (std::size_t a = 0; a < s.args.size(); ++a) {
    std::size_t tabs = 0;
    for (char c : s.args[a]) {
      const auto u = static_cast<unsigned char>(c);
      if (c == '\t' && a == 1) {
        ++tabs;
      } else if (u < 0x20 || u == 0x7F) {
        __builtin_trap();
      }
    }
    if (a == 1 && tabs + 1 != labels) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> parts(1);
  for (std::size_t i = 0; i < size && parts.size() < 64; ++i) {
    if (data[i] == 0) {
      parts.emplace_back();
    } else {
      parts.back() += static_cast<char>(data[i]);
    }
  }
  const std::string title = parts[0];
  std::vector<std::string> labels(parts.begin() + 1, parts.end());
  if (labels.empty()) labels.emplace_back();
  const std::vector<std::string> blank(labels.size());
  const stablerl::PlotOptions o;
  using stablerl::GnuplotScript;
  const std::pair<GnuplotScript, GnuplotScript> pairs[] = {
      {stablerl::queues_script(o, title, 4, 3), stablerl::queues_script(o, "", 4, 3)},
      {stablerl::delta_script(o, title), stablerl::delta_script(o, "")},
      {stablerl::tail_script(o, title), stablerl::tail_script(o, "")},
      {stablerl::drift_script(o, title), stablerl::drift_script(o, "")},
      {stablerl::cost_chart_script("m", title, labels, size % 2),
       stablerl::cost_chart_script("m", "", blank, size % 2)},
      {stablerl::region_chart_script("m", title, labels),
       stablerl::region_chart_script("m", "", blank)},
  };
  for (const auto& [filled, empty] : pairs) {
    if (filled.code != empty.code || filled.args.size() != empty.args.size()) __builtin_trap();
    check_args(filled, labels.size());
  }
  // A stem is a file name part or refused, never code either.
  try {
    const GnuplotScript s = stablerl::cost_chart_script(title, "", labels, false);
    if (s.code.find('\'' + std::string("cost-") + title + ".dat'") == std::string::npos) {
      __builtin_trap();
    }
    for (char c : title) {
      if (c == '\'' || c == '"' || c == '`' || c == '@' || c == '\\') __builtin_trap();
    }
  } catch (const stablerl::Error&) {
  }
  return 0;
}
