#pragma once
// The paper's online policy (Section 3.1): at each step, estimate Q(s_t, .) with a Monte Carlo
// oracle (vanilla or epsilon-grid) and draw the action from the Boltzmann distribution with
// temperature tau. tau = 0 is the greedy planner (argmax, ties uniform).

#include <memory>
#include <string>
#include <utility>

#include "stablerl/planning/oracle.hpp"
#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {

/// Section "lookahead" of a planner's report: gamma, the look-ahead in events and in units of
/// time (B = the model's events per unit time, 1 without a queueing structure), and the
/// discount's horizon 1 / ((1 - gamma) B).
PolicyReport lookahead_report(const Model& model, double gamma, double events);

/// Monte Carlo oracle + Boltzmann choice.
class PlannerPolicy final : public Policy {
 public:
  /// tau >= 0. The oracle's model must outlive the policy. With `view`, the oracle plans on
  /// that work-conserving view of the model and the policy carries out the action the view
  /// would (so no server wastes its capacity).
  PlannerPolicy(std::unique_ptr<Oracle> oracle, double tau,
                std::shared_ptr<const WorkConservingModel> view = nullptr);
  /// Scale-free temperature: the Boltzmann choice uses tau x (max_a Q - min_a Q) at each root,
  /// so the odds between the best and the worst action are always e^(1/tau), whatever the
  /// reward's scale (with r = 1/(1 + c.q), a fixed tau dwarfs the Q gaps at large queues and
  /// the choice turns uniform).
  void set_relative_temperature(bool relative) { relative_ = relative; }

  /// sparse-sampling or grid-sparse-sampling, with a greedy- prefix when tau = 0, unless a
  /// named configuration (rollout, planner) set its own name.
  std::string name() const override;
  void set_name(std::string name) { name_ = std::move(name); }
  ParamMap params() const override;
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  /// Section "lookahead": what the oracle sees ahead, in events (H) and in units of time (H / B,
  /// B the model's events per unit time), and the discount's horizon 1 / ((1 - gamma) B).
  PolicyReport report() const override;
  double expected_samples_per_decision() const override { return oracle_->samples_per_call(); }
  void set_stop_flag(const std::atomic<bool>* stop) override { oracle_->set_stop_flag(stop); }

  const Oracle& oracle() const { return *oracle_; }
  Oracle& oracle() { return *oracle_; }
  double tau() const { return tau_; }

 private:
  std::unique_ptr<Oracle> oracle_;
  double tau_;
  std::shared_ptr<const WorkConservingModel> view_;
  bool relative_ = false;
  std::string name_;
};

}  // namespace stablerl
