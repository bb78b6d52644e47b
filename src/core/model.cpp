#include "stablerl/core/model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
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

// n picks from running_sums's sums in t (the outcome's state and reward written per pick).
void draw_picks(const Transitions& t, std::size_t last, std::size_t d, std::size_t n, Rng& rng,
                std::span<double> next, std::span<double> rewards) {
  const double* cum = t.prob.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = inverse_cdf_pick(rng.uniform(), cum, last - 1);
    std::copy_n(t.states.data() + j * d, d, next.data() + i * d);
    rewards[i] = t.reward;
  }
}

}  // namespace

void Model::sample_one_uniform(State s, std::size_t a, std::size_t n, Rng& rng,
                               std::span<double> next, std::span<double> rewards,
                               Transitions& scratch) const {
  const std::size_t last = running_sums(*this, s, a, scratch);
  draw_picks(scratch, last, dim(), n, rng, next, rewards);
}

SampleSums Model::sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                    bool one_uniform, const SampleWork& work) const {
  const std::span<double> next(work.next, n * dim()), rewards(work.rewards, n);
  // The sums of n drawn children.
  const auto drawn = [&] {
    SampleSums sums;
    for (std::size_t i = 0; i < n; ++i) sums.reward += rewards[i];
    max_rewards(next, n, rewards);
    for (std::size_t i = 0; i < n; ++i) sums.value += rewards[i];
    return sums;
  };
  if (one_uniform && work.memo && dim() <= ValueMemo::kMaxDim) {
    // The default sample_one_uniform's picks (which every model's own must equal, bit for bit)
    // over running sums kept in the memo, each read into its outcome's value. The slot holds
    // the last outcome with mass plus one (`last`, the picks never pass it), R(s, a), then
    // `last` sums and `last` values; it is tagged apart from every model's own tags (the top
    // bit).
    const std::uint64_t tag = (std::uint64_t{1} << 63) | a;
    const double* slot = work.memo->find(s, tag);
    std::array<double, ValueMemo::kMaxValues> local;
    if (!slot) {
      Transitions& t = *work.scratch;
      const std::size_t last = running_sums(*this, s, a, t);
      if (2 * last + 2 > ValueMemo::kMaxValues) {
        // More outcomes than a slot holds: drawn from the sums just checked.
        draw_picks(t, last, dim(), n, rng, next, rewards);
        return drawn();
      }
      // Formed in full before the slot is claimed, so a throwing max_rewards leaves none
      // half-written.
      local[0] = static_cast<double>(last);
      local[1] = t.reward;
      std::copy_n(t.prob.data(), last, local.data() + 2);
      max_rewards(std::span<const double>(t.states.data(), last * dim()), last,
                  std::span<double>(local.data() + 2 + last, last));
      double* out = work.memo->claim(s, tag);
      std::copy_n(local.data(), 2 * last + 2, out);
      slot = out;
    }
    const auto last = static_cast<std::size_t>(slot[0]);
    const double *cum = slot + 2, *value = slot + 2 + last;
    SampleSums sums;
    sums.reward = SampleSums::repeated(slot[1], n);
    for (std::size_t i = 0; i < n; ++i) {
      sums.value += value[inverse_cdf_pick(rng.uniform(), cum, last - 1)];
    }
    return sums;
  }
  if (one_uniform) {
    sample_one_uniform(s, a, n, rng, next, rewards, *work.scratch);
  } else {
    sample(s, a, n, rng, next, rewards);
  }
  return drawn();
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

void check_initial_state(const Model& m, State s, const std::string& field) {
  bool ok = m.valid_state(s);
  for (double x : s) ok = ok && std::abs(x) <= kMaxInitialCoordinate;
  if (!ok) {
    throw Error(field, format_double_list(std::vector<double>(s.begin(), s.end())),
                fmt::format("a state of model {} ({} coordinates, each at most {:g} in size)",
                            m.name(), m.dim(), kMaxInitialCoordinate));
  }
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
