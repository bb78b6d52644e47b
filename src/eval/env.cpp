#include "stablerl/eval/env.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "stablerl/core/error.hpp"

namespace stablerl {

Env::Env(const Model& model, std::uint64_t seed, std::uint64_t horizon)
    : model_(model), seed_(seed), horizon_(horizon), next_(model.dim()) {
  reset();
}

void Env::reset(std::optional<std::uint64_t> seed, std::span<const double> init) {
  if (seed) {
    seed_ = *seed;
    episode_ = 0;
  } else if (t_ > 0) {
    ++episode_;
  }
  if (!init.empty()) check_initial_state(model_, init, "init");
  state_ = init.empty() ? model_.initial_state() : std::vector<double>(init.begin(), init.end());
  t_ = 0;
}

double Env::step(std::size_t action) {
  if (action >= model_.num_actions()) {
    throw Error(
        "action", std::to_string(action),
        fmt::format("an action in [0, {}) of model {}", model_.num_actions(), model_.name()));
  }
  if (truncated()) throw Error("step", std::to_string(t_), "a reset() after the truncation");
  Rng env(seed_, episode_, t_, Task::kEnvironment);
  double reward = 0;
  model_.sample(state_, action, 1, env, next_, std::span<double>(&reward, 1));
  state_.swap(next_);
  ++t_;
  return reward;
}

VectorEnv::VectorEnv(const Model& model, std::size_t num_envs, std::uint64_t seed,
                     std::uint64_t horizon)
    : model_(model), n_(num_envs), d_(model.dim()), seed_(seed), horizon_(horizon) {
  if (num_envs < 1 || num_envs > (std::size_t{1} << 24)) {
    throw Error("num_envs", std::to_string(num_envs), "an integer in [1, 2^24]");
  }
  initial_ = model.initial_state();
  next_.resize(d_);
  reset();
}

void VectorEnv::reset(std::optional<std::uint64_t> seed) {
  if (seed) seed_ = *seed;
  states_.resize(n_ * d_);
  for (std::size_t i = 0; i < n_; ++i)
    std::copy(initial_.begin(), initial_.end(), states_.begin() + static_cast<long>(i * d_));
  t_.assign(n_, 0);
  episode_.assign(n_, 0);
  pending_reset_.assign(n_, 0);
}

void VectorEnv::step(std::span<const std::int64_t> actions, std::span<double> rewards,
                     std::span<std::uint8_t> truncated) {
  if (actions.size() != n_ || rewards.size() != n_ || truncated.size() != n_) {
    throw Error("actions", fmt::format("{} actions", actions.size()),
                fmt::format("one action per environment ({})", n_));
  }
  const auto a_max = static_cast<std::int64_t>(model_.num_actions());
  for (std::size_t i = 0; i < n_; ++i) {
    if (actions[i] < 0 || actions[i] >= a_max) {
      throw Error(fmt::format("actions[{}]", i), std::to_string(actions[i]),
                  fmt::format("an action in [0, {})", a_max));
    }
  }
  for (std::size_t i = 0; i < n_; ++i) {
    double* s = states_.data() + i * d_;
    if (pending_reset_[i]) {
      // Next-step autoreset: the action is ignored, the new episode starts here.
      std::copy(initial_.begin(), initial_.end(), s);
      t_[i] = 0;
      ++episode_[i];
      pending_reset_[i] = 0;
      rewards[i] = 0;
      truncated[i] = 0;
      continue;
    }
    Rng env(seed_, i + episode_[i] * n_, t_[i], Task::kEnvironment);
    model_.sample(State(s, d_), static_cast<std::size_t>(actions[i]), 1, env, next_,
                  rewards.subspan(i, 1));
    std::copy(next_.begin(), next_.end(), s);
    ++t_[i];
    truncated[i] = horizon_ > 0 && t_[i] >= horizon_;
    pending_reset_[i] = truncated[i];
  }
}

}  // namespace stablerl
