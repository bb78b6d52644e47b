// Tabular Q-learning and its model-based twin on a truncated box.

#include "stablerl/planning/q_learning.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <utility>

#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

// The most (state, action) pairs a table may have: 2^28 doubles is 2 GiB.
constexpr std::size_t kMaxPairs = std::size_t{1} << 28;

void check(const Model& model, const TabularConfig& c) {
  if (c.cap < 1) throw Error("cap", std::to_string(c.cap), "an integer >= 1");
  require_in("gamma", c.gamma, 0.0, 1.0, true, true);
  if (c.train_steps < 1) throw Error("train_steps", std::to_string(c.train_steps), ">= 1");
  require_in("epsilon", c.epsilon, 0.0, 1.0, false, false);
  require_in("step_exponent", c.step_exponent, 0.5, 1.0, true, false);
  if (!model.integer_states()) {
    throw Error("model", model.name(), "a model whose states count jobs (a box to tabulate)");
  }
  double pairs = static_cast<double>(model.num_actions());
  for (std::size_t k = 0; k < model.dim(); ++k) pairs *= static_cast<double>(c.cap + 1);
  if (pairs > static_cast<double>(kMaxPairs)) {
    throw Error("cap", std::to_string(c.cap),
                fmt::format("a box of at most 2^28 state-action pairs; {} has {:.3g}", model.name(),
                            pairs));
  }
  if (!c.start.empty() && c.start.size() != model.dim()) {
    throw Error("start", format_double_list(c.start),
                fmt::format("{} coordinates, one per class", model.dim()));
  }
}

TabularSolution empty_table(const Model& model, std::int64_t cap) {
  TabularSolution t;
  t.dim = model.dim();
  t.actions = model.num_actions();
  t.cap = cap;
  std::size_t states = 1;
  for (std::size_t k = 0; k < t.dim; ++k) states *= static_cast<std::size_t>(cap + 1);
  t.q.assign(states * t.actions, 0.0);
  t.visits.assign(states * t.actions, 0);
  return t;
}

std::size_t greedy(const double* q, std::size_t actions) {
  std::size_t best = 0;
  for (std::size_t a = 1; a < actions; ++a) {
    if (q[a] > q[best]) best = a;
  }
  return best;
}

// Transition counts of one (state, action) pair: (next state index, count).
using Counts = std::vector<std::pair<std::uint32_t, std::uint32_t>>;

struct Observed {
  std::unordered_map<std::size_t, Counts> counts;  ///< by pair index
  std::vector<double> reward_sum;                  ///< by pair index
};

// One epsilon-greedy trajectory of Q-learning; where `observed` is given, also counts.
void explore(const Model& model, const TabularConfig& c, TabularSolution& t, Observed* observed) {
  const std::size_t d = t.dim, actions = t.actions;
  std::vector<double> x = c.start.empty() ? model.initial_state() : c.start;
  for (double& v : x) v = std::clamp(std::round(v), 0.0, static_cast<double>(c.cap));
  std::vector<double> next(d);
  double reward = 0;
  Rng explore_rng(c.seed, 0), model_rng(c.seed, 1);
  std::size_t i = t.index(x);
  for (std::uint64_t step = 0; step < c.train_steps; ++step) {
    const std::size_t a =
        explore_rng.uniform() < c.epsilon
            ? std::min(actions - 1, static_cast<std::size_t>(explore_rng.uniform() *
                                                             static_cast<double>(actions)))
            : greedy(t.q.data() + i * actions, actions);
    model.sample(x, a, 1, model_rng, next, std::span<double>(&reward, 1));
    const std::size_t j = t.index(next);
    if (j == SIZE_MAX) {
      throw Error(
          fmt::format("model {} left its box {{0..{}}}^{} while training", model.name(), c.cap, d));
    }
    const std::size_t pair = i * actions + a;
    const double target =
        reward + c.gamma * t.q[j * actions + greedy(t.q.data() + j * actions, actions)];
    const double alpha = std::pow(1.0 + t.visits[pair], -c.step_exponent);
    t.q[pair] += alpha * (target - t.q[pair]);
    if (t.visits[pair] < UINT32_MAX) ++t.visits[pair];
    if (observed) {
      Counts& row = observed->counts[pair];
      auto it = std::find_if(row.begin(), row.end(), [&](const auto& e) { return e.first == j; });
      if (it == row.end()) {
        row.emplace_back(static_cast<std::uint32_t>(j), 1);
      } else {
        ++it->second;
      }
      observed->reward_sum[pair] += reward;
    }
    x.swap(next);
    i = j;
  }
  std::size_t visited = 0;
  for (std::size_t s = 0; s * actions < t.visits.size(); ++s) {
    visited += std::any_of(t.visits.begin() + static_cast<std::ptrdiff_t>(s * actions),
                           t.visits.begin() + static_cast<std::ptrdiff_t>((s + 1) * actions),
                           [](std::uint32_t v) { return v > 0; });
  }
  t.visited_states = visited;
}

// The empirical MDP: counted transitions and mean rewards where a pair was tried; elsewhere the
// pair stays put with the model's reward (its default estimate).
class EmpiricalModel final : public Model {
 public:
  EmpiricalModel(const Model& base, const TabularSolution& t, const Observed& o)
      : base_(base), t_(t), o_(o) {}
  std::string name() const override { return base_.name() + " (empirical)"; }
  ParamMap params() const override { return base_.params(); }
  std::size_t dim() const override { return base_.dim(); }
  std::size_t num_actions() const override { return base_.num_actions(); }
  std::string action_name(std::size_t a) const override { return base_.action_name(a); }
  RewardBounds reward_bounds() const override { return base_.reward_bounds(); }
  void sample(State, std::size_t, std::size_t, Rng&, std::span<double>,
              std::span<double>) const override {
    throw Error("the empirical model of model-based-q is solved, never sampled");
  }
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override {
    const std::size_t pair = t_.index(s) * t_.actions + a;
    if (t_.visits[pair] > 0) return o_.reward_sum[pair] / t_.visits[pair];
    return base_.deterministic_reward() ? base_.reward(s, a) : 0.0;
  }
  bool transitions(State s, std::size_t a, Transitions& out) const override {
    out.clear();
    const std::size_t pair = t_.index(s) * t_.actions + a;
    out.reward = reward(s, a);
    const auto it = o_.counts.find(pair);
    if (it == o_.counts.end()) {
      out.prob.push_back(1.0);
      out.states.insert(out.states.end(), s.begin(), s.end());
      return true;
    }
    double total = 0;
    for (const auto& e : it->second) total += e.second;
    const std::size_t side = static_cast<std::size_t>(t_.cap) + 1;
    for (const auto& [j, n] : it->second) {
      out.prob.push_back(n / total);
      std::size_t rest = j;
      const std::size_t at = out.states.size();
      out.states.resize(at + t_.dim);
      for (std::size_t k = t_.dim; k-- > 0;) {
        out.states[at + k] = static_cast<double>(rest % side);
        rest /= side;
      }
    }
    return true;
  }
  bool has_transitions() const override { return true; }
  bool integer_states() const override { return true; }

 private:
  const Model& base_;
  const TabularSolution& t_;
  const Observed& o_;
};

}  // namespace

std::size_t TabularSolution::index(State s) const {
  const double top = static_cast<double>(cap);
  std::size_t i = 0;
  for (std::size_t k = 0; k < dim; ++k) {
    if (!(s[k] >= 0 && s[k] <= top) || s[k] != std::floor(s[k])) return SIZE_MAX;
    i = i * static_cast<std::size_t>(cap + 1) + static_cast<std::size_t>(s[k]);
  }
  return i;
}

TabularSolution train_q_learning(const Model& model, const TabularConfig& config) {
  check(model, config);
  TabularSolution t = empty_table(model, config.cap);
  explore(model, config, t, nullptr);
  return t;
}

TabularSolution train_model_based(const Model& model, const TabularConfig& config) {
  check(model, config);
  TabularSolution t = empty_table(model, config.cap);
  if (t.q.size() > kMaxStoredQValues) {
    throw Error("cap", std::to_string(config.cap),
                fmt::format("a box of at most 2^25 state-action pairs for model-based-q; {} "
                            "has {}",
                            model.name(), t.q.size()));
  }
  Observed o;
  o.reward_sum.assign(t.q.size(), 0.0);
  explore(model, config, t, &o);
  const EmpiricalModel empirical(model, t, o);
  ValueIterationConfig vc{config.gamma, config.cap};
  vc.tolerance = 1e-8;
  ValueIterationSolution sol = solve_discounted(empirical, vc);
  t.q = std::move(sol.q);
  return t;
}

TabularPolicy::TabularPolicy(std::string name, std::shared_ptr<const TabularSolution> table,
                             std::size_t default_action, ParamMap params)
    : name_(std::move(name)),
      table_(std::move(table)),
      default_action_(default_action),
      params_(std::move(params)) {}

Decision TabularPolicy::decide(State s, Rng&, Rng&) {
  Decision d;
  d.action = default_action_;
  const std::size_t i = table_->index(s);
  if (i == SIZE_MAX) return d;
  // Greedy among the actions tried here: an untried pair's Q is its initial 0, which for a
  // cost (negative reward) would look better than anything measured.
  const std::size_t actions = table_->actions;
  const double* q = table_->q.data() + i * actions;
  const std::uint32_t* n = table_->visits.data() + i * actions;
  bool any = false;
  for (std::size_t a = 0; a < actions; ++a) {
    if (n[a] > 0 && (!any || q[a] > q[d.action])) {
      d.action = a;
      any = true;
    }
  }
  return d;
}

std::unique_ptr<Policy> TabularPolicy::clone() const {
  return std::make_unique<TabularPolicy>(*this);
}

}  // namespace stablerl
