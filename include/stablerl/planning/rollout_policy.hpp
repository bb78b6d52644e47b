#pragma once
// Rollout policy improvement (Bertsekas and Tsitsiklis 1996, Section 6.1.1): at state s, for
// every distinct action a, C times draw s' ~ P(. | s, a) and simulate a base policy from s' for
// L steps; Q(s, a) = R(s, a) + gamma mean_i G_i(a), G_i the discounted return of rollout i. The
// i-th draw of every action uses the same random stream (common random numbers), so the C
// paired differences G_i(a) - G_i(b) carry the comparison with far less noise than either Q.
//
// The improvement step is exact only for exact Q; with C noisy rollouts the argmax among
// near-equal actions follows the noise, which can make the result worse than the base. So the
// policy keeps the base policy's own action unless the best action beats it by more than
// `margin` standard errors of the paired mean difference (margin 0: the plain argmax; where
// all C paired differences are equal the spread is 0 and any positive difference switches).
//
// On a work-conserving view the actions that the view carries out the same way are one action:
// each is evaluated once.

#include <cstdint>
#include <memory>
#include <vector>

#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {

/// The rollout policy's parameters.
struct RolloutConfig {
  std::int64_t width = 4;    ///< C, rollouts per action
  std::int64_t steps = 100;  ///< L, steps of each rollout
  double gamma = 0.99;
  double margin = 1.0;  ///< standard errors by which the best action must beat the base's
  bool crn = true;
};

/// One-step look-ahead with base-policy rollouts; `model` (and `view`, when given: the model
/// plans and acts through it) must outlive it; `base` must not plan.
class RolloutPolicy final : public Policy {
 public:
  RolloutPolicy(const Model& model, std::unique_ptr<Policy> base, RolloutConfig config,
                std::shared_ptr<const WorkConservingModel> view = nullptr);
  /// rollout (the registry's name for it).
  std::string name() const override { return name_; }
  void set_name(std::string name) { name_ = std::move(name); }
  ParamMap params() const override;
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  double expected_samples_per_decision() const override;
  /// Section "lookahead" as for the planners (one event ahead, then L steps of the base).
  PolicyReport report() const override;
  /// Decisions so far where the best action did not clear the margin and the base's was kept.
  std::uint64_t kept_base() const { return kept_base_; }

 private:
  const Model& model_;
  std::shared_ptr<const WorkConservingModel> view_;
  const Model& plan_model_;  // the view when given, else the model
  RolloutConfig config_;
  RolloutLeaf leaf_;
  std::string name_ = "rollout";
  std::vector<std::size_t> distinct_;
  std::vector<double> values_;
  struct Worker {
    RolloutLeaf leaf;
    std::vector<double> next;
  };
  std::vector<std::unique_ptr<Worker>> workers_;  // one per thread of the arena
  std::uint64_t decisions_ = 0, kept_base_ = 0, switched_ = 0;
};

}  // namespace stablerl
