// Work-conserving actions: no server idles while a class it can serve holds jobs.

#include "stablerl/planning/work_conserving.hpp"

#include <algorithm>
#include <array>
#include <vector>

namespace stablerl {
namespace {

constexpr std::size_t kInlineServers = 16;

bool works(const QueueingModel& q, State s, std::size_t a, std::size_t srv) {
  const int k = q.served_class(a, srv);
  return k >= 0 && s[static_cast<std::size_t>(k)] > 0;
}

// The nonempty class server srv serves with the largest c mu, or -1 when it has none.
int best_nonempty(const QueueingModel& q, State s, std::size_t srv) {
  int best = -1;
  double best_value = 0;
  for (std::size_t k = 0; k < q.num_classes(); ++k) {
    const double mu = q.service_rate(srv, k);
    if (mu <= 0 || !(s[k] > 0)) continue;  // a NaN count holds no job, as in works()
    const double v = q.holding_cost(k) * mu;
    if (best < 0 || v > best_value) {
      best = static_cast<int>(k);
      best_value = v;
    }
  }
  return best;
}

// Independent servers: action a with every server that does not work at s (served(srv) is
// none or an empty class) put on pick(srv) where that is a class; a itself when none changes.
template <class Served, class Pick>
std::size_t put_to_work(const QueueingModel& q, std::size_t servers, State s, std::size_t a,
                        Served&& served, Pick&& pick) {
  std::array<int, kInlineServers> inline_choice{};
  std::vector<int> heap;
  int* choice = inline_choice.data();
  if (servers > kInlineServers) {
    heap.resize(servers);
    choice = heap.data();
  }
  bool changed = false;
  for (std::size_t srv = 0; srv < servers; ++srv) {
    choice[srv] = served(srv);
    if (choice[srv] >= 0 && s[static_cast<std::size_t>(choice[srv])] > 0) continue;
    const int k = pick(srv);
    if (k >= 0) {
      choice[srv] = k;
      changed = true;
    }
  }
  return changed ? q.action_for(std::span<const int>(choice, servers)) : a;
}

}  // namespace

std::size_t wasted_servers(const QueueingModel& q, State s, std::size_t a) {
  std::size_t n = 0;
  for (std::size_t srv = 0; srv < q.num_servers(); ++srv) {
    n += !works(q, s, a, srv) && best_nonempty(q, s, srv) >= 0;
  }
  return n;
}

std::size_t work_conserving_action(const QueueingModel& q, std::size_t actions, State s,
                                   std::size_t a) {
  const std::size_t servers = q.num_servers();
  if (q.independent_servers()) {
    return put_to_work(
        q, servers, s, a, [&](std::size_t srv) { return q.served_class(a, srv); },
        [&](std::size_t srv) { return best_nonempty(q, s, srv); });
  }
  const std::size_t own = wasted_servers(q, s, a);
  if (own == 0) return a;
  // Whole actions: the fewest wasted servers, preferring those that keep a's working servers
  // on the classes a gives them; the lowest index among equals.
  std::size_t pick = a, fewest = own;
  bool pick_agrees = true;
  for (std::size_t b = 0; b < actions; ++b) {
    const std::size_t n = wasted_servers(q, s, b);
    bool agrees = true;
    for (std::size_t srv = 0; srv < servers && agrees; ++srv) {
      agrees = !works(q, s, a, srv) || q.served_class(b, srv) == q.served_class(a, srv);
    }
    if (n < fewest || (n == fewest && agrees && !pick_agrees)) {
      pick = b;
      fewest = n;
      pick_agrees = agrees;
    }
  }
  return pick;
}

WorkConservingModel::WorkConservingModel(const Model& base)
    : base_(base),
      q_(require_queueing(base, "work_conserving")),
      actions_(base.num_actions()),
      servers_(q_.num_servers()),
      classes_(q_.num_classes()),
      independent_(q_.independent_servers()) {
  // Built from the reference, whose cost per call grows with the actions where the servers
  // are not independent (it compares whole actions): that case is tabulated only while the
  // work stays below about 2^22 such comparisons.
  const bool fits = classes_ < 32 && (std::size_t{1} << classes_) <= kMaxPatternEntries / actions_;
  if (fits && (independent_ ||
               (std::size_t{1} << classes_) * actions_ <= (std::size_t{1} << 22) / actions_)) {
    // work_conserving_action reads s only as s_k > 0: its value at a 0/1 state of each
    // pattern is its value at every state with that pattern.
    const std::size_t patterns = std::size_t{1} << classes_;
    by_pattern_.resize(patterns * actions_);
    std::vector<double> x(classes_);
    for (std::size_t p = 0; p < patterns; ++p) {
      for (std::size_t k = 0; k < classes_; ++k) x[k] = static_cast<double>((p >> k) & 1);
      for (std::size_t a = 0; a < actions_; ++a) {
        by_pattern_[p * actions_ + a] =
            static_cast<std::uint32_t>(work_conserving_action(q_, actions_, x, a));
      }
    }
    return;
  }
  if (!independent_) return;
  for (std::size_t a = 0; a < actions_; ++a) {
    for (std::size_t srv = 0; srv < servers_; ++srv) served_.push_back(q_.served_class(a, srv));
  }
  // best_nonempty's pick is the first nonempty class in this order: c mu descending, the lower
  // index first among ties (a stable sort of the class order).
  by_cmu_.resize(servers_);
  for (std::size_t srv = 0; srv < servers_; ++srv) {
    std::vector<int>& order = by_cmu_[srv];
    for (std::size_t k = 0; k < q_.num_classes(); ++k) {
      if (q_.service_rate(srv, k) > 0) order.push_back(static_cast<int>(k));
    }
    const auto cmu = [&](int k) {
      const auto kk = static_cast<std::size_t>(k);
      return q_.holding_cost(kk) * q_.service_rate(srv, kk);
    };
    std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return cmu(x) > cmu(y); });
  }
}

std::span<const std::uint32_t> WorkConservingModel::effective_actions(State s) const {
  if (by_pattern_.empty()) return {};
  std::size_t pattern = 0;
  for (std::size_t k = 0; k < classes_; ++k) {
    pattern |= static_cast<std::size_t>(s[k] > 0) << k;
  }
  return std::span<const std::uint32_t>(by_pattern_).subspan(pattern * actions_, actions_);
}

std::size_t WorkConservingModel::effective(State s, std::size_t a) const {
  if (!by_pattern_.empty()) return effective_actions(s)[a];
  if (!independent_) return work_conserving_action(q_, actions_, s, a);
  const int* served = served_.data() + a * servers_;
  return put_to_work(
      q_, servers_, s, a, [served](std::size_t srv) { return served[srv]; },
      [&](std::size_t srv) {
        for (const int k : by_cmu_[srv]) {
          if (s[static_cast<std::size_t>(k)] > 0) return k;
        }
        return -1;
      });
}

void WorkConservingModel::sample(State s, std::size_t a, std::size_t n, Rng& rng,
                                 std::span<double> next, std::span<double> rewards) const {
  base_.sample(s, effective(s, a), n, rng, next, rewards);
}

double WorkConservingModel::reward(State s, std::size_t a) const {
  return base_.reward(s, effective(s, a));
}

double WorkConservingModel::max_reward(State s) const {
  return base_.reward_ignores_action() ? base_.max_reward(s) : Model::max_reward(s);
}

void WorkConservingModel::max_rewards(std::span<const double> states, std::size_t n,
                                      std::span<double> out) const {
  if (base_.reward_ignores_action()) return base_.max_rewards(states, n, out);
  Model::max_rewards(states, n, out);
}

SampleSums WorkConservingModel::sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                                  bool one_uniform, const SampleWork& work) const {
  // The base's one-uniform draws are those of Model's default over the same transitions (each
  // model's override is tested bit for bit against it), so either kind may be handed on.
  if (base_.reward_ignores_action()) {
    return base_.sample_value_sums(s, effective(s, a), n, rng, one_uniform, work);
  }
  return Model::sample_value_sums(s, a, n, rng, one_uniform, work);
}

bool WorkConservingModel::transitions(State s, std::size_t a, Transitions& out) const {
  return base_.transitions(s, effective(s, a), out);
}

}  // namespace stablerl
