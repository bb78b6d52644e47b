#pragma once
// Reinforcement-learning environments over the generative models, for learning loops (the
// Python module's Env and VectorEnv stand on these). Transitions draw from the same keyed
// streams as the simulator: environment i at step t of its episode e uses the stream
// (seed, i + e * num_envs, t, environment), so the first episode of environment i replays
// replication i of a `stablerl run` with the same seed, step for step.
//
// The task never ends (terminated is always false); an episode is truncated after `horizon`
// steps (0: never). VectorEnv resets a truncated environment on the step after the one that
// reported the truncation (Gymnasium 1.x's next-step autoreset): that step ignores the action,
// returns the initial state with reward 0, and starts the new episode.

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

/// One environment.
class Env {
 public:
  /// `model` must outlive the environment.
  Env(const Model& model, std::uint64_t seed, std::uint64_t horizon = 0);
  /// Starts episode 0 (or the next one) from `init` (empty: the model's initial state); a seed
  /// restarts the episode count under that seed.
  void reset(std::optional<std::uint64_t> seed = std::nullopt, std::span<const double> init = {});
  /// Applies `action`; returns the reward R(s_t, a_t). Throws stablerl::Error for an action out
  /// of range or a step after truncation without a reset.
  double step(std::size_t action);
  State state() const { return state_; }
  std::uint64_t t() const { return t_; }
  bool truncated() const { return horizon_ > 0 && t_ >= horizon_; }
  const Model& model() const { return model_; }

 private:
  const Model& model_;
  std::uint64_t seed_, horizon_, episode_ = 0, t_ = 0;
  std::vector<double> state_, next_;
};

/// num_envs environments stepped together.
class VectorEnv {
 public:
  VectorEnv(const Model& model, std::size_t num_envs, std::uint64_t seed,
            std::uint64_t horizon = 0);
  /// Resets every environment to episode 0 under `seed` (if given) from the initial state.
  void reset(std::optional<std::uint64_t> seed = std::nullopt);
  /// One step of every environment: actions[i] for environment i. Writes rewards[i] and
  /// truncated[i]; the new states are states().
  void step(std::span<const std::int64_t> actions, std::span<double> rewards,
            std::span<std::uint8_t> truncated);
  /// Flat: environment i's state at [i * dim, (i + 1) * dim).
  std::span<const double> states() const { return states_; }
  std::size_t num_envs() const { return n_; }
  const Model& model() const { return model_; }

 private:
  const Model& model_;
  std::size_t n_, d_;
  std::uint64_t seed_, horizon_;
  std::vector<double> states_, next_;
  std::vector<std::uint64_t> t_, episode_;
  std::vector<std::uint8_t> pending_reset_;
  std::vector<double> initial_;
};

}  // namespace stablerl
