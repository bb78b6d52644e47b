#pragma once
// The adaptive planner of Section 3.3 (Theorem 3): the planner tunes delta itself.
//
// delta_0 = delta0 (1 by default). The decision at step t uses delta_t: temperature
// tau_t = tau_scale sqrt(delta_t) (Theorem 1's delta = tau^2) and oracle parameters derived
// from delta_t by a schedule. After deciding, the policy applies the paper's test to the state
// it decided on: for t >= 1, if ||s_t|| >= ln^2 t then delta_{t+1} = delta_t / 2, else
// delta_{t+1} = delta_t. At t = 0 there is no test (ln 0 is undefined); at t = 1 the threshold
// ln^2 1 = 0 is met by every state, so the first halving always happens at t = 1.
//
// Schedules:
//   theory  H and C of Lemma 1 (vanilla oracle) or Lemma 2 (grid oracle, eps from Lemma 2 too)
//           exactly; astronomically expensive for all but the largest delta.
//   capped  H = min(H_max, max(1, ceil(log_gamma delta))),
//           C = min(C_max, max(1, ceil(c0 / delta^2 ln(1 / delta)))).
// A halving whose next parameters would exceed the sample budget per decision is not taken
// (delta stays, and the summary counts it as blocked), so a run never overruns its budget.
//
// The policy counts its own decisions to know t: each replication owns a fresh clone that is
// asked once per step, in order.

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "stablerl/core/param_spec.hpp"
#include "stablerl/planning/oracle.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

enum class DeltaSchedule { kTheory, kCapped };
DeltaSchedule parse_delta_schedule(std::string_view field, std::string_view text);

/// Parameters of the adaptive planner.
struct AdaptiveConfig {
  std::string oracle = "vanilla";  ///< vanilla or grid
  DeltaSchedule schedule = DeltaSchedule::kCapped;
  double delta0 = 1.0;  ///< in (0, 1]
  std::int64_t h_max = 5, c_max = 8;
  double c0 = 0.1;         ///< > 0
  double tau_scale = 1.0;  ///< > 0
  double gamma = 0.9;
  double eps = 1.0;   ///< grid spacing under the capped schedule
  double zeta = 1.0;  ///< Lipschitz constant of V* (theory schedule, grid oracle)
  bool draw_leaves = false;
  double budget = 1e8;  ///< samples per decision never exceeded (the run's budget)
  double memory = std::numeric_limits<double>::infinity();  ///< bytes its oracle may hold
  /// Throws stablerl::Error naming the first parameter out of AdaptivePolicy::schema()'s ranges.
  void validate() const;
  /// The config for resolved parameters (AdaptivePolicy::schema()) and the run's budget.
  static AdaptiveConfig from(const Params& params, double budget);
};

/// Oracle parameters for one delta.
struct ScheduledParams {
  double delta, tau, eps;
  std::int64_t width, depth;
};

/// Adaptive-delta Boltzmann planner.
class AdaptivePolicy final : public Policy {
 public:
  AdaptivePolicy(const Model& model, AdaptiveConfig config);
  /// The typed parameters (every AdaptiveConfig field but the budget, which is the run's).
  static ParamSchema schema();

  std::string name() const override { return "adaptive"; }
  ParamMap params() const override;
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  /// The samples a decision draws at delta0 / 2 (the value after the first, certain, halving):
  /// what the cost guard checks before a run.
  double expected_samples_per_decision() const override;
  /// delta, tau, C and H in force at each step.
  std::vector<std::string> step_columns() const override;
  /// final_delta, halvings, blocked_halvings and the steps after which delta halved.
  PolicyReport report() const override;
  void set_stop_flag(const std::atomic<bool>* stop) override;

  /// What the schedule gives for delta (throws for a theory schedule on an unbounded reward).
  ScheduledParams schedule(double delta) const;
  /// Upper bound of the samples one decision at these parameters draws.
  double samples_at(const ScheduledParams& p) const;
  /// Upper bound of the bytes its oracle holds at these parameters.
  double memory_at(const ScheduledParams& p) const;
  /// The most memory_at over every delta the budget lets the schedule reach.
  double memory_bound() const;

  /// The test of Section 3.3: should delta halve after seeing a state of norm `norm` at t?
  static bool halves(std::uint64_t t, double norm);

  double delta() const { return delta_; }
  std::uint64_t blocked_halvings() const { return blocked_; }

 private:
  Oracle& oracle_for(const ScheduledParams& p);

  const Model& model_;
  AdaptiveConfig config_;
  double delta_;
  std::uint64_t t_ = 0, blocked_ = 0;
  std::vector<std::uint64_t> halved_at_;
  // The oracle of the current (C, H, eps). delta only falls, so the schedule never returns to
  // earlier parameters: one oracle at a time is enough.
  std::unique_ptr<Oracle> oracle_;
  ScheduledParams oracle_params_{};
  const std::atomic<bool>* stop_ = nullptr;
};

}  // namespace stablerl
