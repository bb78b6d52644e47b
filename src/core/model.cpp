#include "stablerl/core/model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "stablerl/core/error.hpp"
#include "stablerl/core/inverse_cdf.hpp"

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

void Model::require_explicit_transitions(const std::string& field) const {
  if (has_transitions() && deterministic_reward()) return;
  throw Error(field, "true",
              "a model with explicit transitions and a deterministic reward (" + name() + " has " +
                  (has_transitions() ? "a random reward" : "no explicit transitions") + ")");
}

void explicit_transitions(const Model& m, State s, std::size_t a, Transitions& out) {
  if (!m.transitions(s, a, out)) {
    throw Error("transitions", m.name(), "explicit transitions for every state and action");
  }
  const std::size_t n = out.size(), d = m.dim();
  if (out.states.size() != n * d) {
    throw Error("transitions",
                m.name() + " " + std::to_string(out.states.size()) + " next-state values",
                std::to_string(n * d) + " (" + std::to_string(n) + " outcomes of " +
                    std::to_string(d) + " coordinates)");
  }
}

namespace {

// The transitions of (s, a) with their probabilities replaced by the running sums, checked as
// untrusted input; returns the index of the last outcome with mass, plus one.
std::size_t running_sums(const Model& m, State s, std::size_t a, Transitions& scratch) {
  m.require_explicit_transitions("one_uniform");
  explicit_transitions(m, s, a, scratch);
  std::size_t last = 0;
  double acc = 0;
  for (std::size_t j = 0; j < scratch.size(); ++j) {
    const double p = scratch.prob[j];
    if (!(p >= 0 && p <= std::numeric_limits<double>::max())) {  // false for NaN too
      throw Error("transitions", m.name() + " probability " + format_double(p),
                  "finite probabilities >= 0");
    }
    if (p > 0) last = j + 1;
    scratch.prob[j] = acc += p;
  }
  if (!(std::fabs(acc - 1.0) <= 1e-9)) {
    throw Error("transitions", m.name() + " probabilities summing to " + format_double(acc),
                "a sum of 1 (within 1e-9)");
  }
  return last;
}

}  // namespace

void Model::sample_one_uniform(State s, std::size_t a, std::size_t n, Rng& rng,
                               std::span<double> next, std::span<double> rewards,
                               Transitions& scratch) const {
  const std::size_t last = running_sums(*this, s, a, scratch), d = dim();
  const double* cum = scratch.prob.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = inverse_cdf_pick(rng.uniform(), cum, last - 1);
    std::copy_n(scratch.states.data() + j * d, d, next.data() + i * d);
    rewards[i] = scratch.reward;
  }
}

SampleSums Model::sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                    bool one_uniform, const SampleWork& work) const {
  if (one_uniform && work.memo && dim() <= ValueMemo::kMaxDim) {
    // The default sample_one_uniform's picks (which every model's own must equal, bit for bit)
    // over running sums kept in the memo, each read into its outcome's value. The slot holds
    // the last outcome with mass plus one, R(s, a), the outcome count m, the m sums and the m
    // values; it is tagged apart from every model's own tags (the top bit).
    const std::uint64_t tag = (std::uint64_t{1} << 63) | a;
    const double* slot = work.memo->find(s, tag);
    if (!slot) {
      Transitions& t = *work.scratch;
      const std::size_t last = running_sums(*this, s, a, t), m = t.size();
      if (2 * m + 3 <= ValueMemo::kMaxValues) {
        double* out = work.memo->claim(s, tag);
        out[0] = static_cast<double>(last);
        out[1] = t.reward;
        out[2] = static_cast<double>(m);
        std::copy_n(t.prob.data(), m, out + 3);
        max_rewards(t.states, m, std::span<double>(out + 3 + m, m));
        slot = out;
      }
      // Beyond the slot the draws below list the transitions again (unchecked input is read
      // twice, checked both times).
    }
    if (slot) {
      const auto last = static_cast<std::size_t>(slot[0]);
      const auto m = static_cast<std::size_t>(slot[2]);
      const double *cum = slot + 3, *value = slot + 3 + m;
      SampleSums sums;
      for (std::size_t i = 0; i < n; ++i) sums.reward += slot[1];
      for (std::size_t i = 0; i < n; ++i) {
        sums.value += value[inverse_cdf_pick(rng.uniform(), cum, last - 1)];
      }
      return sums;
    }
  }
  const std::span<double> next(work.next, n * dim()), rewards(work.rewards, n);
  if (one_uniform) {
    sample_one_uniform(s, a, n, rng, next, rewards, *work.scratch);
  } else {
    sample(s, a, n, rng, next, rewards);
  }
  SampleSums sums;
  for (std::size_t i = 0; i < n; ++i) sums.reward += rewards[i];
  max_rewards(next, n, rewards);
  for (std::size_t i = 0; i < n; ++i) sums.value += rewards[i];
  return sums;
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
