// libFuzzer target for the trajectory.csv reader (what `stablerl plot` reads back): any input
// must parse into a table whose indices are in range, or be refused with stablerl::Error.
// Anything else (a crash, another exception, a sanitizer report) is a bug.

#include <cstddef>
#include <cstdint>
#include <string>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/run_files.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const stablerl::TrajectoryTable tt = stablerl::parse_trajectory_csv(text, "fuzz.csv");
    if (tt.rep.size() != tt.t.size() || tt.l1.size() != tt.t.size()) __builtin_trap();
    for (std::uint32_t r : tt.rep) {
      if (r >= tt.reps || r >= (1u << 31)) __builtin_trap();
    }
    for (double x : tt.l1) {
      if (!(x >= 0)) __builtin_trap();
    }
  } catch (const stablerl::Error&) {
  }
  return 0;
}
