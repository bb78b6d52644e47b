#pragma once
// A controlled reflected random walk on {0, 1, 2, ...}: action "down" moves the walker down with
// probability p and up otherwise, action "up" the reverse; the walk is reflected at 0
// (x' = max(x +- 1, 0)). Reward 1/(1 + x) plus, when noise > 0, an independent
// Uniform(-noise/2, noise/2) term, so the reward is random.
//
// It is the smallest model that exercises every planner path: p = 1, noise = 0 is deterministic
// (exact finite-horizon dynamic programming is a closed loop), noise > 0 gives random rewards,
// and "down" with p > 1/2 is a stable policy with geometric stationary tail.

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl {

struct RandomWalkParams {
  double p = 0.7;      ///< probability of moving in the chosen direction, in [0.5, 1]
  double noise = 0.0;  ///< width of the reward noise, in [0, 1)
  double init = 0.0;   ///< starting position, a nonnegative integer
};

/// One-dimensional controlled random walk; actions "down" (0) and "up" (1).
class RandomWalk final : public Model {
 public:
  explicit RandomWalk(RandomWalkParams p);
  /// The typed parameters; defaults from RandomWalkParams{}.
  static ParamSchema schema();

  std::string name() const override { return "random_walk"; }
  ParamMap params() const override;
  std::size_t dim() const override { return 1; }
  std::size_t num_actions() const override { return 2; }
  std::string action_name(std::size_t a) const override { return a == 0 ? "down" : "up"; }
  RewardBounds reward_bounds() const override;
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override;
  bool deterministic_reward() const override { return p_.noise == 0.0; }
  double reward(State s, std::size_t a) const override;
  bool transitions(State s, std::size_t a, Transitions& out) const override;
  bool has_transitions() const override { return deterministic_reward(); }
  bool integer_states() const override { return true; }
  std::optional<double> increment_bound() const override { return 1.0; }
  std::vector<double> initial_state() const override { return {p_.init}; }
  bool valid_state(State s) const override;

 private:
  RandomWalkParams p_;
};

}  // namespace stablerl
