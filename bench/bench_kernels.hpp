#pragma once
// Timing kernels shared by bench/ (Google Benchmark) and `stablerl bench`. Every speed is
// reported next to floors measured in the same process and interleaved with it: a round times
// the measured kernel, then each floor, back to back, and the figures are the medians (and
// minima) over rounds of the per-round ratios, so that load on the machine hits the kernel and
// its floors alike. Every time is the calling thread's CPU time (CLOCK_THREAD_CPUTIME_ID), not
// wall time: a descheduled thread does not run up its clock.
//
// The floors of an oracle point: (a) the pcg64 uniforms its samples consume (uniforms per
// sample x samples), (b) one uniform per sample (so that a ratio cannot hide behind the cost of
// the generator), (c) the same number of model samples drawn alone, in batches of C from the
// root.

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "stablerl/core/model.hpp"

namespace stablerl::bench {

/// The calling thread's CPU time in seconds (clock_gettime(CLOCK_THREAD_CPUTIME_ID)).
double thread_seconds();

/// The process's resident-set high-water mark in KiB (getrusage ru_maxrss).
std::int64_t peak_rss_kib();

/// A timed loop: how much work it did and how long it took (thread CPU seconds).
struct Timing {
  std::uint64_t units = 0;  ///< calls, samples or uniforms, as named by the kernel
  std::uint64_t samples = 0;
  double seconds = 0;
  double sink = 0;  ///< folded results, so the compiler cannot drop the work
  double per_second() const { return seconds > 0 ? static_cast<double>(units) / seconds : 0; }
};

/// Draws `count` 53-bit uniforms from pcg64 (stablerl::Rng), four at a time (RngBlock<4>).
Timing rng_uniforms(std::uint64_t count, std::uint64_t seed = 1);
/// Draws `count` next states of (s, a) in batches of `batch`, cycling over the actions, by
/// Model::sample or, with `one_uniform`, Model::sample_one_uniform.
Timing model_samples(const Model& model, State s, std::uint64_t count, std::size_t batch,
                     std::uint64_t seed = 1, bool one_uniform = false);
/// The pcg64 outputs one model sample of (s, a) consumes, averaged over `samples` samples drawn
/// as model_samples draws them: counted by finding the generator's next output in a second copy
/// of the stream (a measurement, not the model's documentation).
double uniforms_per_sample(const Model& model, State s, std::size_t batch,
                           std::uint64_t samples = 4096, bool one_uniform = false);
/// Calls the vanilla oracle at s until `min_seconds` have passed (at least once).
Timing vanilla_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                      double gamma, double min_seconds, std::uint64_t seed = 1);
/// Calls the grid oracle (fresh tables each call) at s until `min_seconds` have passed.
Timing grid_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                   double gamma, double eps, double min_seconds, std::uint64_t seed = 1);

/// Bytes one stored grid state costs at most: a copy of grid_state_bytes in
/// src/planning/grid_oracle.cpp (an internal function there), which GridOracle::memory_bound
/// multiplies by its state bound.
double grid_state_bytes(double dim, double actions, double width, double depth);

// --- The reference --------------------------------------------------------------------------

/// The vanilla sparse-sampling oracle on two_queue (defaults: lambda = (0.3, 0.3),
/// mu = (0.9, 0.9), service first, reward 1 / (1 + q1 + q2)) written the way a peer C++
/// implementation usually is: std::mt19937 with std::bernoulli_distribution, a std::vector state
/// copied per sample, a recursion returning V. Leaves have V^H = 0 and, as in stablerl, the last
/// level uses R(x, a) directly (no draws), so both draw the same samples per call.
class PeerSparseSampling {
 public:
  PeerSparseSampling(int width, int depth, double gamma, unsigned seed,
                     std::vector<double> lambda = {0.3, 0.3}, std::vector<double> mu = {0.9, 0.9});
  /// Q^0(root, a) for a = serve1, serve2.
  std::vector<double> q(const std::vector<double>& root);
  /// Samples drawn since construction.
  std::uint64_t samples() const { return samples_; }

 private:
  double reward(const std::vector<double>& x) const { return 1.0 / (1.0 + x[0] + x[1]); }
  std::vector<double> step(const std::vector<double>& x, int a);
  double q_value(const std::vector<double>& x, int a, int level);
  double value(const std::vector<double>& x, int level);

  int width_, depth_;
  double gamma_;
  std::mt19937 gen_;
  std::vector<std::bernoulli_distribution> arrive_, serve_;
  std::uint64_t samples_ = 0;
};

// --- Interleaved rounds ---------------------------------------------------------------------

/// One piece of work timed in every round: `calls` is how many oracle calls one run stands for,
/// so that per-call times compare across kernels that do different amounts of work.
struct Kernel {
  std::string name;
  double calls = 1;
  std::function<Timing()> run;
};

/// Runs kernels[0], kernels[1], ... back to back, `rounds` times. For each kernel: the median
/// and minimum seconds per call over rounds and, for kernels[i], i >= 1, the median, minimum and
/// maximum over rounds of the ratio (kernels[0] time / kernels[i] time) per call, both from the
/// same round. Kernels run when their turn comes, so a later kernel may read what an earlier one
/// of the same round stored (a floor sized to the oracle's samples).
nlohmann::json interleaved(const std::vector<Kernel>& kernels, int rounds);

/// How a report times its points: about `seconds` of the measured kernel per point, split over
/// `rounds` rounds (each kernel runs at least once per round).
struct RoundPlan {
  double seconds = 1;
  int rounds = 5;
};

/// Model samples alone (batches of 4 from s), with the pcg64 and one-uniform-per-sample floors.
nlohmann::json model_samples_report(const Model& model, State s, RoundPlan plan);

/// How the vanilla oracle draws a (node, action)'s C children: the model's own samples, one
/// uniform each (SparseSamplingConfig::one_uniform) or outcome counts (::counts).
enum class VanillaDraw { kSamples, kOneUniform, kCounts };

/// The vanilla oracle at each (C, H) with its three floors, on `model` from s, drawing by
/// `draw`.
nlohmann::json oracle_report(const Model& model, State s,
                             const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                             double gamma, RoundPlan plan,
                             VanillaDraw draw = VanillaDraw::kSamples);

/// stablerl's vanilla oracle on two_queue (defaults) against PeerSparseSampling at (C, H), from
/// s, in the same rounds, with the three floors; "speedup" is the reference's time per call
/// over stablerl's; `draw`: how stablerl's draws. "careful" times CarefulSparseSampling
/// (careful_kernel.hpp) in the same rounds: "oracle_over_careful" is stablerl's time per call
/// over the careful kernel's (above 1: stablerl is slower).
nlohmann::json reference_report(const Model& two_queue, State s, std::int64_t width,
                                std::int64_t depth, double gamma, RoundPlan plan,
                                VanillaDraw draw = VanillaDraw::kSamples);

/// The grid oracle at each (C, H) with its three floors and its memory: the grid states stored
/// (the most after any call), those times grid_state_bytes, GridOracle::memory_bound, and the
/// growth of the process's peak RSS while the point ran (0 when an earlier point had already
/// pushed the peak higher).
/// `counts`: with outcome counts (GridOracleConfig::counts).
nlohmann::json grid_report(const Model& model, State s,
                           const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                           double gamma, double eps, RoundPlan plan, bool counts = false);

/// Samples per decision of both oracles at equal (C, H): the vanilla count is exact (its tree
/// has a fixed shape), the grid count is measured from s.
nlohmann::json oracle_sample_counts(const Model& model, State s, std::int64_t width,
                                    const std::vector<std::int64_t>& depths, double gamma,
                                    double eps);

/// The largest H whose vanilla oracle call at width C takes at most `seconds` of CPU time, with
/// its timing.
nlohmann::json vanilla_largest_within(const Model& model, State s, std::int64_t width, double gamma,
                                      double seconds);

/// One oracle size for parallel_report.
struct ParallelPoint {
  std::string oracle;  ///< "vanilla" or "grid" (eps = 1)
  std::int64_t width = 8, depth = 6;
  double gamma = 0.9;
  bool counts = false;       ///< outcome counts
  bool one_uniform = false;  ///< vanilla: one uniform per sample
};

/// Both cores inside one decision: the oracle at `point` with parallel = false in an arena of
/// one thread, and with parallel = true in arenas of one and two threads, the three timed back
/// to back in each round on the wall clock (the process's CPU time beside it), the same calls
/// in each. Reports the median time per call of each and, per round, the speed-up of two
/// threads over the sequential oracle and over the parallel one on one thread, and the ratio of
/// CPU time (two threads over one: the work the second thread adds).
nlohmann::json parallel_report(const Model& model, State s, const ParallelPoint& point,
                               RoundPlan plan);

}  // namespace stablerl::bench
