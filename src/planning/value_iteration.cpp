#include "stablerl/planning/value_iteration.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "box_mdp.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {
namespace {

// Above this many (state, action, outcome) entries the tables would not fit comfortably in the
// 24 GiB this tool is sized for (12 bytes each).
constexpr double kMaxEntries = 5e8;

void decode(std::size_t index, std::size_t dim, std::size_t side, std::vector<double>& x) {
  for (std::size_t i = dim; i-- > 0;) {
    x[i] = static_cast<double>(index % side);
    index /= side;
  }
}

// Row-major index of an integer state in {0..cap}^dim; throws stablerl::Error outside the box.
std::size_t box_index(State s, std::size_t dim, std::int64_t cap) {
  const std::size_t side = static_cast<std::size_t>(cap) + 1;
  std::size_t idx = 0;
  if (s.size() != dim) {
    throw Error("state", std::to_string(s.size()) + " coordinates",
                std::to_string(dim) + " coordinates");
  }
  for (double x : s) {
    if (!(x >= 0) || x > static_cast<double>(cap) || x != std::floor(x)) {
      throw Error("state coordinate", format_double(x),
                  fmt::format("an integer in [0, {}] (the value-iteration box)", cap));
    }
    idx = idx * side + static_cast<std::size_t>(x);
  }
  return idx;
}

}  // namespace

std::size_t ValueIterationSolution::index(State s) const {
  return box_index(s, dim, cap);
}

std::size_t ValueIterationSolution::nearest_index(State s) const {
  std::size_t side = static_cast<std::size_t>(cap) + 1, idx = 0;
  for (double x : s) {
    double c = std::clamp(std::round(x), 0.0, static_cast<double>(cap));
    idx = idx * side + static_cast<std::size_t>(c);
  }
  return idx;
}

namespace detail {

std::size_t BoxMdp::index(State s) const {
  return box_index(s, dim, static_cast<std::int64_t>(side) - 1);
}

void BoxMdp::decode(std::size_t i, std::vector<double>& x) const {
  stablerl::decode(i, dim, side, x);
}

BoxMdp build_box(const Model& model, std::int64_t cap) {
  if (cap < 1) throw Error("cap", std::to_string(cap), "an integer >= 1");
  if (!model.has_transitions()) {
    throw Error("value-iteration needs explicit transitions, which model " + model.name() +
                " does not offer with these parameters");
  }
  BoxMdp box;
  box.dim = model.dim();
  box.actions = model.num_actions();
  box.side = static_cast<std::size_t>(cap) + 1;
  const double states_d = std::pow(static_cast<double>(box.side), static_cast<double>(box.dim));
  if (states_d * static_cast<double>(box.actions) > kMaxEntries / 4) {
    throw Error("cap", std::to_string(cap),
                fmt::format("a box of at most {:.3g} (state, action) pairs; (M+1)^d |A| = {:.3g}",
                            kMaxEntries / 4, states_d * static_cast<double>(box.actions)));
  }
  box.states = static_cast<std::size_t>(states_d);
  box.reward.resize(box.states * box.actions);
  box.row_start.reserve(box.states * box.actions + 1);
  box.row_start.push_back(0);
  Transitions tr;
  std::vector<double> x(box.dim);
  for (std::size_t i = 0; i < box.states; ++i) {
    box.decode(i, x);
    for (std::size_t a = 0; a < box.actions; ++a) {
      model.transitions(x, a, tr);
      box.reward[i * box.actions + a] = tr.reward;
      for (std::size_t j = 0; j < tr.size(); ++j) {
        box.prob.push_back(tr.prob[j]);
        box.target.push_back(
            static_cast<std::uint32_t>(box.index(State(tr.states.data() + j * box.dim, box.dim))));
      }
      box.row_start.push_back(box.prob.size());
      if (static_cast<double>(box.prob.size()) > kMaxEntries) {
        throw Error(
            "cap", std::to_string(cap),
            fmt::format("a box whose transition table has at most {:.3g} entries", kMaxEntries));
      }
    }
  }
  return box;
}

}  // namespace detail

double box_memory_bound(const Model& model, std::int64_t cap) {
  const double d = static_cast<double>(model.dim()), a = static_cast<double>(model.num_actions());
  const double states = std::pow(static_cast<double>(cap) + 1, d);
  double outcomes = 1;
  if (model.has_transitions()) {
    // Interior states have every outcome that a boundary state has, and more.
    const std::vector<double> middle(model.dim(), static_cast<double>(cap / 2));
    Transitions tr;
    for (std::size_t act = 0; act < model.num_actions(); ++act) {
      if (model.transitions(middle, act, tr))
        outcomes = std::max(outcomes, static_cast<double>(tr.size()));
    }
  }
  const double pairs = states * a;
  return pairs * 24 + pairs * outcomes * 12 + states * 20;
}

ValueIterationSolution solve_discounted(const Model& model, ValueIterationConfig config) {
  require_in("gamma", config.gamma, 0.0, 1.0, true, true);
  if (config.horizon < 0) {
    throw Error("horizon", std::to_string(config.horizon), "0 (infinite) or an integer >= 1");
  }
  const detail::BoxMdp box = detail::build_box(model, config.cap);
  const std::size_t n = box.states, actions = box.actions;
  ValueIterationSolution sol;
  sol.dim = box.dim;
  sol.actions = actions;
  sol.cap = config.cap;
  sol.gamma = config.gamma;
  sol.v.assign(n, 0.0);
  sol.q.assign(n * actions, 0.0);
  std::vector<double> v_next(n);
  const double factor = config.gamma / (1.0 - config.gamma);
  const bool finite = config.horizon > 0;
  const std::int64_t sweeps = finite ? config.horizon : config.max_iterations;
  for (sol.iterations = 1; sol.iterations <= sweeps; ++sol.iterations) {
    double change = 0;
    for (std::size_t i = 0; i < n; ++i) {
      double best = -INFINITY;
      for (std::size_t a = 0; a < actions; ++a) {
        std::size_t row = i * actions + a;
        double qa = box.reward[row] + config.gamma * box.expect(row, sol.v);
        sol.q[row] = qa;
        best = std::max(best, qa);
      }
      v_next[i] = best;
      change = std::max(change, std::fabs(best - sol.v[i]));
    }
    sol.v.swap(v_next);
    if (finite) continue;
    sol.error_bound = factor * change;
    if (sol.error_bound < config.tolerance) break;
  }
  if (finite) sol.iterations = config.horizon;
  if (!finite && sol.error_bound >= config.tolerance) {
    throw Error(fmt::format("value iteration did not reach tolerance {:.3g} in {} iterations",
                            config.tolerance, config.max_iterations));
  }
  // V is exactly max_a Q of the last sweep, so the policy below is greedy for the returned V.
  sol.policy.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t best = 0;
    for (std::size_t a = 1; a < actions; ++a) {
      // Within 1e-12 counts as a tie, so that floating-point noise cannot pick a side.
      if (sol.q[i * actions + a] > sol.q[i * actions + best] + 1e-12) best = a;
    }
    sol.policy[i] = static_cast<std::uint32_t>(best);
  }
  return sol;
}

ValueIterationPolicy::ValueIterationPolicy(std::shared_ptr<const ValueIterationSolution> solution)
    : solution_(std::move(solution)) {}

ParamMap ValueIterationPolicy::params() const {
  if (!std::isnan(solution_->gain)) {
    return {{"cap", std::to_string(solution_->cap)},
            {"average", "true"},
            {"objective", "average"},
            {"gain", format_double(solution_->gain)}};
  }
  return {{"cap", std::to_string(solution_->cap)},
          {"average", "false"},
          {"objective", "discounted"},
          {"gamma", format_double(solution_->gamma)},
          {"error_bound", format_double(solution_->error_bound)}};
}

Decision ValueIterationPolicy::decide(State s, Rng&, Rng&) {
  Decision d;
  d.action = solution_->policy[solution_->nearest_index(s)];
  return d;
}

std::unique_ptr<Policy> ValueIterationPolicy::clone() const {
  return std::make_unique<ValueIterationPolicy>(*this);
}

}  // namespace stablerl
