#pragma once
// Leaf values V-hat for the Monte Carlo oracles: the paper's oracle (Section 3.1) takes "an
// estimate of value function V-hat" as an input and sets V^H = V-hat at the leaves; its
// experiments, and stablerl's default, use V-hat = 0. With V-hat = 0 and gamma = 0.9 per event
// the planner sees H events ahead and nothing beyond, which on a uniformized network can make
// the bad priority look optimal. The leaves here see further:
//
//   zero     V-hat = 0 (the paper's experiments).
//   frozen   V-hat(s) = max_a R(s, a) / (1 - gamma): the discounted reward of staying at s, a
//            scaled Lyapunov function for the linear reward (minus c.s / (1 - gamma)). For any
//            policy, |V^pi(s) - R(s) / (1 - gamma)| <= L nu gamma / (1 - gamma)^2 when R is
//            L-Lipschitz in ||.||_1 and the state moves at most nu per step in ||.||_1
//            (sum_t gamma^t |R(s_t) - R(s)| <= sum_t gamma^t L nu t): the error is the same
//            constant at every state, so leaves are ranked by their holding cost.
//   fluid    the discounted reward along the fluid path s + t d(a) with each coordinate stopped
//            at 0, d(a) = E[s' - s | s, a] the mean drift of action a at s (from the model's
//            explicit transitions), maximised over a: the first-order term the frozen leaf
//            leaves out (a queue that grows under every action costs more than one that
//            drains). Closed form for the linear reward -sum c_k s_k, a sum over the
//            discounting horizon otherwise.
//   rollout  the discounted reward of a base policy (any registered policy that does not plan)
//            simulated for L steps from the leaf, averaged over R rollouts. Truncation error:
//            gamma^L |V^pi(s_L)|, at most gamma^L max|R| / (1 - gamma) for a bounded reward,
//            and gamma^L c_max (||s||_1 + L nu + nu gamma / (1 - gamma)) / (1 - gamma) for
//            the linear reward (rollout_tail_bound).
//
// For the bounded reward 1/(1 + c.s) every leaf is in the reward's own units: frozen is
// 1/((1 + c.s)(1 - gamma)) and shrinks toward 0 at large queues, so it weighs a leaf by how
// far its queues are from empty, and a rollout leaf averages the same bounded rewards.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// A leaf value V-hat; an instance may keep scratch (a rollout's base policy), so each oracle
/// owns its own clone.
class LeafValue {
 public:
  virtual ~LeafValue() = default;
  /// zero, frozen, fluid or rollout.
  virtual std::string kind() const = 0;
  /// V-hat(s); rollouts draw from rng.
  virtual double value(State s, Rng& rng) = 0;
  /// Model samples one value() draws (a rollout's steps); 0 for the analytic leaves.
  virtual double samples_per_value() const { return 0.0; }
  /// Every parameter in use, for summaries.
  virtual ParamMap params() const = 0;
  virtual std::unique_ptr<LeafValue> clone() const = 0;
};

/// The rollout leaf: the discounted reward of `base` over `steps` steps, averaged over `count`
/// rollouts. `model` must outlive it; `base` must not plan.
class RolloutLeaf final : public LeafValue {
 public:
  RolloutLeaf(const Model& model, std::unique_ptr<Policy> base, std::int64_t steps,
              std::int64_t count, double gamma);
  std::string kind() const override { return "rollout"; }
  double value(State s, Rng& rng) override;
  double samples_per_value() const override {
    return static_cast<double>(steps_) * static_cast<double>(count_);
  }
  ParamMap params() const override;
  std::unique_ptr<LeafValue> clone() const override;
  /// A bound on |V^pi(s) - the untruncated return| for one rollout from s: gamma^L times a
  /// bound on |V^pi| at the state reached (see the file comment); +inf when the model gives no
  /// increment bound and the reward is unbounded.
  double tail_bound(State s) const;
  /// The base policy (its decide() is what the rollouts follow).
  Policy& base() const { return *base_; }

 private:
  const Model& model_;
  std::unique_ptr<Policy> base_;
  std::int64_t steps_, count_;
  double gamma_;
  std::vector<double> cur_, next_;
};

/// The typed leaf parameters every oracle takes: leaf, rollout_policy, rollout_steps,
/// rollout_count (their only definition).
ParamSchema leaf_params();

/// The leaf the parameters name for `model` at discount gamma; nullptr for `zero` (the oracles'
/// fast path). Throws stablerl::Error naming the field when the model cannot support it (fluid
/// needs explicit transitions and a deterministic reward; rollout a base policy that runs on
/// the model without planning).
std::shared_ptr<const LeafValue> make_leaf(const Model& model, const Params& params, double gamma);

/// The base policy `spec` for rollouts on `model`; throws stablerl::Error naming rollout_policy
/// when it plans (a rollout of a planner would nest one search in every step of another).
std::unique_ptr<Policy> make_base_policy(const Model& model, const std::string& spec);

/// The fluid leaf's discounted sum for one coordinate: sum_{t >= 0} gamma^t max(0, x + d t).
double fluid_discounted_sum(double x, double d, double gamma);

}  // namespace stablerl
