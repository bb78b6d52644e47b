#pragma once
// Work-conserving action sets for planners on queueing models. A server that idles, or serves
// an empty class, while a class it can serve holds jobs, wastes capacity; on a re-entrant line
// the exact advantage of serving can be far below a sampled tree's noise, so the planner picks
// such actions nearly at random. WorkConservingModel removes them from the planner's view: at
// each state an action is carried out as work_conserving_action(state, action), so idling
// actions become copies of working ones at every node of the tree, not only at the root.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl {

/// How many servers action `a` leaves idle, or serving an empty class, at state s while a class
/// they can serve holds jobs.
std::size_t wasted_servers(const QueueingModel& q, State s, std::size_t a);

/// The action `a` (of `actions`) with every server that would waste its capacity at state s put to
/// work: on the nonempty class it can serve with the largest c_k mu[s][k] (the lowest index among
/// ties). Models whose servers are not independent (a switch's exclusive groups) get the
/// first whole action that leaves the fewest servers without work and agrees with `a` on the
/// servers `a` keeps working. Actions that waste nothing are returned unchanged.
std::size_t work_conserving_action(const QueueingModel& q, std::size_t actions, State s,
                                   std::size_t a);

/// `base` with work_conserving_action applied to every action before it acts; everything else
/// is base's. `base` must outlive it.
class WorkConservingModel final : public Model {
 public:
  explicit WorkConservingModel(const Model& base);
  std::string name() const override { return base_.name(); }
  ParamMap params() const override { return base_.params(); }
  std::size_t dim() const override { return base_.dim(); }
  std::size_t num_actions() const override { return base_.num_actions(); }
  std::string action_name(std::size_t a) const override { return base_.action_name(a); }
  RewardBounds reward_bounds() const override { return base_.reward_bounds(); }
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override;
  bool deterministic_reward() const override { return base_.deterministic_reward(); }
  double reward(State s, std::size_t a) const override;
  bool reward_ignores_action() const override { return base_.reward_ignores_action(); }
  /// Where the base's reward ignores the action, every mapped action has the same reward, so
  /// these are the base's (its batched and memoized paths); else Model's loops over reward.
  double max_reward(State s) const override;
  void max_rewards(std::span<const double> states, std::size_t n,
                   std::span<double> out) const override;
  /// The base's sums for the action `a` maps to at s (the same draws as sample()), where the
  /// base's reward ignores the action; else Model's. With one_uniform this rests on the base's
  /// sample_one_uniform being Model's default over its transitions, bit for bit, as the
  /// Model contract asks of every override (the view's own one-uniform draws are the default
  /// over the base's transitions).
  SampleSums sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng, bool one_uniform,
                               const SampleWork& work) const override;
  bool transitions(State s, std::size_t a, Transitions& out) const override;
  bool has_transitions() const override { return base_.has_transitions(); }
  const QueueingModel* queueing() const override { return base_.queueing(); }
  bool integer_states() const override { return base_.integer_states(); }
  std::optional<double> increment_bound() const override { return base_.increment_bound(); }
  std::optional<StepBounds> step_bounds() const override { return base_.step_bounds(); }
  std::optional<double> reachable_states(std::int64_t h) const override {
    return base_.reachable_states(h);
  }
  std::vector<double> initial_state() const override { return base_.initial_state(); }
  bool valid_state(State s) const override { return base_.valid_state(s); }
  std::optional<double> lyapunov(State s) const override { return base_.lyapunov(s); }
  double norm(State s) const override { return base_.norm(s); }
  /// The action base carries out for `a` at s: work_conserving_action(q, actions, s, a), from
  /// tables built once (a planner asks for every action at every state it visits, and the
  /// queueing model's virtual calls per server and class were half of a policy search's time).
  /// The mapping depends on s only through which classes hold jobs, so with up to
  /// kMaxPatternEntries (pattern, action) pairs it is one lookup.
  std::size_t effective(State s, std::size_t a) const;
  /// effective(s, a) for every action a, where the view has its pattern table (a view of the
  /// table's row for s); else empty, and effective() is asked per action.
  std::span<const std::uint32_t> effective_actions(State s) const;

  /// Above this many (nonempty-class pattern, action) pairs the view maps actions per call.
  static constexpr std::size_t kMaxPatternEntries = std::size_t{1} << 16;

 private:
  const Model& base_;
  const QueueingModel& q_;
  std::size_t actions_, servers_, classes_;
  bool independent_;
  std::vector<std::uint32_t> by_pattern_;  // [pattern x actions], bit k of pattern: s_k > 0
  std::vector<int> served_;                // actions x servers: q.served_class
  std::vector<std::vector<int>> by_cmu_;   // per server: its classes, largest c mu first
};

}  // namespace stablerl
