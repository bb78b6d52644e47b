#pragma once
// Tabular learning on a truncated box: the paper's Section 1 foil. A table over {0..M}^d learns
// only where its training trajectory went; elsewhere its estimates stay at their initial values,
// and outside the box it has nothing at all, so it acts by a default action there, which on a
// queueing model may serve an empty queue or idle. Two learners:
//   q-learning      Watkins' Q-learning along one epsilon-greedy trajectory of the truncated
//                   model, step size alpha = (1 + n(s, a))^-omega at the n-th update of (s, a)
//                   (omega in (1/2, 1]: the Robbins-Monro conditions; Even-Dar and Mansour's
//                   polynomial rates), Q initialised to 0.
//   model-based-q   the same exploration, counting transitions; the empirical MDP (an unvisited
//                   pair stays where it is: the default estimate) solved by value iteration.
// Both train before the run and act greedily, frozen, while it runs.

#include <cstdint>
#include <memory>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// How a tabular learner trains.
struct TabularConfig {
  std::int64_t cap = 20;  ///< the box {0..M}^d
  double gamma = 0.99;
  std::uint64_t train_steps = 1000000;
  double epsilon = 0.1;        ///< probability of a uniformly random action while training
  double step_exponent = 0.6;  ///< omega: alpha_n = (1 + n)^-omega (q-learning only)
  std::uint64_t seed = 1;      ///< the training trajectory's stream
  /// Where training starts (default: the model's initial state, clamped to the box).
  std::vector<double> start;
};

/// A learned table: Q(x, a) at [index(x) * actions + a] and the visits of each pair.
struct TabularSolution {
  std::size_t dim = 0, actions = 0;
  std::int64_t cap = 0;
  std::vector<double> q;
  std::vector<std::uint32_t> visits;
  /// States the training trajectory visited at least once.
  std::size_t visited_states = 0;
  /// Index of an integer state inside the box; SIZE_MAX outside it.
  std::size_t index(State s) const;
};

/// Q-learning on `truncated_model` (a queueing model truncated at config.cap); throws
/// stablerl::Error naming the setting for a bad config, or when the model has no truncation.
TabularSolution train_q_learning(const Model& truncated_model, const TabularConfig& config);
/// The model-based variant (transitions counted, the empirical MDP solved at config.gamma).
TabularSolution train_model_based(const Model& truncated_model, const TabularConfig& config);

/// Acts greedily by a learned table inside the box, among the actions tried at the state (the
/// lowest among ties), and by `default_action` at states never visited and outside the box.
class TabularPolicy final : public Policy {
 public:
  TabularPolicy(std::string name, std::shared_ptr<const TabularSolution> table,
                std::size_t default_action, ParamMap params);
  std::string name() const override { return name_; }
  ParamMap params() const override { return params_; }
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  const TabularSolution& table() const { return *table_; }

 private:
  std::string name_;
  std::shared_ptr<const TabularSolution> table_;
  std::size_t default_action_;
  ParamMap params_;
};

}  // namespace stablerl
