#pragma once
// Timing kernels shared by bench/ (Google Benchmark) and `stablerl bench`. Every speed is
// reported next to a floor measured in the same process: the time to draw the same random
// numbers alone, and the time to draw the same model samples alone.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stablerl/core/model.hpp"

namespace stablerl::bench {

/// A timed loop: how much work it did and how long it took.
struct Timing {
  std::uint64_t units = 0;  ///< calls, samples or uniforms, as named by the kernel
  std::uint64_t samples = 0;
  double seconds = 0;
  double sink = 0;  ///< folded results, so the compiler cannot drop the work
  double per_second() const { return seconds > 0 ? static_cast<double>(units) / seconds : 0; }
};

/// The fastest of three runs of a timing kernel.
template <class F>
Timing fastest_of_three(F&& f) {
  Timing best = f();
  for (int i = 0; i < 2; ++i) {
    Timing t = f();
    if (t.seconds < best.seconds) best = t;
  }
  return best;
}

/// Draws `count` 53-bit uniforms.
Timing rng_uniforms(std::uint64_t count, std::uint64_t seed = 1);
/// Draws `count` next states of (s, a) in batches of `batch`, cycling over the actions.
Timing model_samples(const Model& model, State s, std::uint64_t count, std::size_t batch,
                     std::uint64_t seed = 1);
/// Calls the vanilla oracle at s until `min_seconds` have passed (at least once).
Timing vanilla_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                      double gamma, double min_seconds, std::uint64_t seed = 1);

/// Calls the grid oracle (fresh tables each call) at s until `min_seconds` have passed.
Timing grid_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                   double gamma, double eps, double min_seconds, std::uint64_t seed = 1);

/// The grid oracle at each (C, H): decisions and samples per second next to the floor (the
/// same number of model samples drawn alone, in batches of C) and to the raw uniforms.
nlohmann::json grid_report(const Model& model, State s,
                           const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                           double gamma, double eps, double uniforms_per_sample,
                           double min_seconds);

/// Samples per decision of both oracles at equal (C, H): the vanilla count is exact (its tree
/// has a fixed shape), the grid count is measured from s.
nlohmann::json oracle_sample_counts(const Model& model, State s, std::int64_t width,
                                    const std::vector<std::int64_t>& depths, double gamma,
                                    double eps);

/// The largest H whose vanilla oracle call at width C takes at most `seconds`, with its timing.
nlohmann::json vanilla_largest_within(const Model& model, State s, std::int64_t width, double gamma,
                                      double seconds);

/// The oracle at each (C, H) with its two floors, on `model` from state s; `uniforms_per_sample`
/// is how many uniforms one model sample consumes (K + 1 for single_server).
nlohmann::json oracle_report(const Model& model, State s,
                             const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                             double gamma, double uniforms_per_sample, double min_seconds);

}  // namespace stablerl::bench
