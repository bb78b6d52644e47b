#pragma once
// Figures of a run over its replications: means with standard errors of the per-replication
// summaries, costs per decision, and the averages of what the policy reported.

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "stablerl/eval/simulate.hpp"

namespace stablerl {

/// Mean and standard error across replications of one per-replication figure.
struct MeanSe {
  double mean = 0, se = 0;
};

/// Figures over the replications that simulated at least one step (a replication that an
/// interrupt stopped before its first step counts in none of them).
struct Aggregate {
  std::uint64_t replications = 0;  ///< replications the figures cover
  MeanSe time_avg_l1;              ///< time-average of ||q||_1
  MeanSe final_l1;                 ///< ||s_T||_1
  MeanSe mean_reward;
  /// mean_reward_controlled over the replications (NaN mean where the run had none).
  MeanSe mean_reward_controlled{NAN, NAN};
  double max_l1 = 0;               ///< over every step of every replication
  std::vector<MeanSe> frac_above;  ///< per level
  double samples_per_decision = 0;
  double states_per_decision = 0;   ///< distinct states below the root per planner call
  double decisions_per_second = 0;  ///< all decisions / wall time of the run
  std::uint64_t decisions = 0;
  /// The policy's report section (e.g. "adaptive") and each of its figures over replications.
  std::string policy_section;
  std::vector<std::pair<std::string, MeanSe>> policy_figures;
};

Aggregate aggregate(const SimulationResult& result);

/// Mean and standard error of xs (se 0 for fewer than two values).
MeanSe mean_se(const std::vector<double>& xs);

}  // namespace stablerl
