#pragma once
// Stability diagnostics computed from the replications of a run, the way a queueing theorist
// would check Definition 1 empirically: tail probabilities with confidence intervals, return
// times to level sets, the drift of the Lyapunov function by level (Condition 2), a growth test
// over the second half of the run, Theorem 3's envelope ||s_t|| / ln^2 t, and a verdict. Every
// figure is a typed field; report.hpp turns a report into diagnostics.json.
//
// The growth test estimates the slope b of ||s_t|| over the last 90% of the run (T' steps) by
// batch means within
// replications (stability.cpp explains the batch sizes and the fallback to the across-replication
// interval when batches stay correlated). The verdict compares the implied rise over the window,
// b T', with the window's mean level m:
//   unstable      some replication's own rise is above `rise_threshold` (default 0.25) even at
//                 its lower bound (Bonferroni over the replications), or the pooled lower bound
//                 is above it;
//   stable        the pooled upper bound of b T' / m is below the threshold, or below twice it
//                 while b's upper bound is also below 0.5% of the mean one-step change of
//                 ||s|| (a growth rate tied to the chain's own scale, which keeps the test's
//                 power where the level is low and the relative rise noisy);
//   inconclusive  otherwise, or with fewer than 2 replications.
// A null-recurrent system (zero drift) grows like sqrt(t): its rise over the window is about
// 0.95 of its level, so it is never called stable with enough replications.

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace stablerl {

struct StabilityOptions {
  std::vector<double> tail_levels;    ///< b for P(||s_t|| > b); empty: 8 levels up to the max
  std::vector<double> return_levels;  ///< b for return times to {L <= b}; empty: median, q90
  std::size_t drift_bins = 12;
  double rise_threshold = 0.25;
};

/// P(||s_t|| > b) over the second half, mean of the replications' fractions with its 95% CI.
struct TailPoint {
  double b = 0, p = 0, lo = 0, hi = 0, se = 0;
};

/// Excursions above {L <= b} over the whole run: their lengths, and the replications that
/// ended outside. Statistics of no excursion are NaN.
struct ReturnTimes {
  double b = 0;
  std::size_t excursions = 0, never_returned = 0;
  double mean = 0, median = 0, q90 = 0, q99 = 0, max = 0;
};

/// The empirical drift E[L(s_{t+1}) - L(s_t) | L(s_t) in [from, to)].
struct DriftBin {
  double from = 0, to = 0, mean_level = 0, count = 0, drift = 0;
  double se = 0;  ///< NaN with a single step in the bin
};

/// The trend of ||s_t|| (the model's norm, Euclidean unless the model says otherwise) over the
/// last 90% of the run (the first 10% is warm-up): its slope per step with a 95% interval, by batch
/// means within replications or, where those stay correlated, across replications (`method` says
/// which).
struct Growth {
  double slope = 0, slope_lo = 0, slope_hi = 0;  ///< of ||s_t|| per step, 95% interval
  double mean_level = 0;                         ///< mean of ||s_t|| over the window
  double rise_over_window = 0;                   ///< slope (T/2) / mean_level
  double rise_threshold = 0;
  double step_scale = 0;  ///< the mean one-step change |n_{t+1} - n_t| over the window
  std::string method;
  std::size_t from = 0, to = 0;  ///< the trend window [from, to): the last 90% of the run
};

/// Theorem 3's envelope: the largest ||s_t|| / ln^2 t (t >= 3) and where it was reached.
struct Envelope {
  double max_norm_over_log2t = 0;
  std::size_t at_t = 0;
};

/// The verdict and its evidence.
struct StabilityReport {
  std::size_t steps = 0, replications = 0;
  std::size_t window_from = 0, window_to = 0;  ///< the second half [from, to)
  std::vector<TailPoint> tail;
  std::vector<ReturnTimes> return_times;
  std::vector<DriftBin> drift;
  Growth growth;
  Envelope envelope;
  std::string verdict;                           ///< stable, unstable or inconclusive
  std::string reason;                            ///< one sentence
  double slope = 0, slope_lo = 0, slope_hi = 0;  ///< = growth.slope, slope_lo, slope_hi
};

/// norms[r][t] = ||s_t|| and lyapunov[r][t] = L(s_t) of replication r, t = 0..T-1.
StabilityReport diagnose(const std::vector<std::span<const double>>& norms,
                         const std::vector<std::span<const double>>& lyapunov,
                         const StabilityOptions& options = {});

/// The 0.975 quantile of Student's t with df degrees of freedom (df >= 1), from Boost.Math.
double student_t975(std::size_t df);
/// The p quantile of Student's t with df > 0 degrees of freedom.
double student_t_quantile(double p, double df);

}  // namespace stablerl
