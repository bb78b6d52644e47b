#include "stablerl/core/model.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

bool RewardBounds::bounded() const {
  return std::isfinite(lo) && std::isfinite(hi);
}

double Model::reward(State, std::size_t) const {
  throw Error(name() + " has a random reward; reward(s, a) is defined only for deterministic ones");
}

double Model::max_reward(State s) const {
  double best = reward(s, 0);
  for (std::size_t a = 1; a < num_actions(); ++a) best = std::max(best, reward(s, a));
  return best;
}

void Model::max_rewards(std::span<const double> states, std::size_t n,
                        std::span<double> out) const {
  const std::size_t d = dim();
  for (std::size_t i = 0; i < n; ++i) out[i] = max_reward(states.subspan(i * d, d));
}

bool Model::transitions(State, std::size_t, Transitions&) const {
  return false;
}

std::optional<StepBounds> Model::step_bounds() const {
  const std::optional<double> nu = increment_bound();
  if (!nu) return std::nullopt;
  const double d = static_cast<double>(dim());
  return StepBounds{std::vector<double>(dim(), *nu), std::vector<double>(dim(), *nu), d * *nu,
                    d * *nu};
}

std::vector<double> Model::initial_state() const {
  return std::vector<double>(dim(), 0.0);
}

bool Model::valid_state(State s) const {
  if (s.size() != dim()) return false;
  for (double x : s) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

std::optional<double> Model::lyapunov(State s) const {
  return l2_norm(s);
}

double Model::norm(State s) const {
  return l2_norm(s);
}

double l1_norm(State s) {
  double acc = 0;
  for (double x : s) acc += std::fabs(x);
  return acc;
}

double l2_norm(State s) {
  double acc = 0;
  for (double x : s) acc += x * x;
  return std::sqrt(acc);
}

}  // namespace stablerl
