#include "stablerl/planning/value_iteration.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "box_mdp.hpp"
#include "box_sweep.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {
namespace {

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

}  // namespace detail

double box_memory_bound(const Model& model, std::int64_t cap) {
  return detail::box_bytes(model, cap, true);
}

ValueIterationSolution solve_discounted(const Model& model, ValueIterationConfig config) {
  require_in("gamma", config.gamma, 0.0, 1.0, true, true);
  if (config.horizon == 0) require_in("tolerance", config.tolerance, 0.0, INFINITY, true, true);
  if (config.horizon < 0) {
    throw Error("horizon", std::to_string(config.horizon), "0 (infinite) or an integer >= 1");
  }
  if (config.max_iterations < 1) {
    throw Error("max_iterations", std::to_string(config.max_iterations), ">= 1");
  }
  const detail::BoxMdp box = detail::build_box(model, config.cap, config.lost_jobs);
  const std::size_t n = box.states, actions = box.actions;
  ValueIterationSolution sol;
  sol.dim = box.dim;
  sol.actions = actions;
  sol.cap = config.cap;
  sol.gamma = config.gamma;
  sol.lost_charges = box.charges;
  sol.v.assign(n, 0.0);
  sol.policy.assign(n, 0);
  const detail::Backup backup{config.gamma, 1.0};
  const bool keep_q = config.store_q && n * actions <= kMaxStoredQValues;
  std::vector<double> q;
  if (config.horizon > 0) {
    // Exactly H Jacobi backups from V = 0: the H-step values, Q from the last one.
    std::vector<double> next(n);
    for (std::int64_t t = 1; t <= config.horizon; ++t) {
      if (t == config.horizon && keep_q) detail::q_values(box, config.gamma, sol.v, q);
      detail::sweep_jacobi(box, backup, detail::Choice::kBest, sol.v, &next, sol.policy);
      sol.v.swap(next);
    }
    sol.iterations = config.horizon;
  } else {
    // Gauss-Seidel sweeps: a gamma-contraction with the same fixed point as Jacobi, so
    // |V - V*| <= gamma / (1 - gamma) * (the last sweep's largest change) still holds.
    const double factor = config.gamma / (1.0 - config.gamma);
    sol.error_bound = INFINITY;
    double limit = 0;
    for (sol.iterations = 1; sol.iterations <= config.max_iterations; ++sol.iterations) {
      const detail::SweepStats st =
          detail::sweep_in_place(box, backup, detail::Choice::kBest, sol.v, sol.policy);
      sol.error_bound = factor * st.change;
      limit = config.tolerance * std::max(1.0, st.size);
      if (sol.error_bound < limit) break;
    }
    if (sol.error_bound >= limit) {
      throw Error(fmt::format(
          "value iteration did not reach tolerance {:.3g} (relative to max |V|) in {} sweeps: "
          "error bound {:.3g}",
          config.tolerance, config.max_iterations, sol.error_bound));
    }
    // The policy is greedy for the V returned.
    std::vector<double> scratch(n);
    detail::sweep_jacobi(box, backup, detail::Choice::kBest, sol.v, &scratch, sol.policy);
    if (keep_q) detail::q_values(box, config.gamma, sol.v, q);
  }
  sol.q = std::move(q);
  return sol;
}

ValueIterationPolicy::ValueIterationPolicy(std::shared_ptr<const ValueIterationSolution> solution)
    : solution_(std::move(solution)) {}

ValueIterationPolicy::ValueIterationPolicy(std::shared_ptr<const ValueIterationSolution> solution,
                                           std::shared_ptr<const Model> truncated_model,
                                           NonIdling non_idling)
    : solution_(std::move(solution)), model_(std::move(truncated_model)), non_idling_(non_idling) {
  if (non_idling_ != NonIdling::kOff) {
    if (!model_) throw Error("non_idling", "on", "off without the truncated model");
    require_queueing(*model_, "non_idling");
  }
}

ValueIterationPolicy::ValueIterationPolicy(const ValueIterationPolicy& other)
    : Policy(other),
      solution_(other.solution_),
      model_(other.model_),
      non_idling_(other.non_idling_),
      outside_(other.outside_ ? other.outside_->clone() : nullptr) {}

void ValueIterationPolicy::set_outside(std::unique_ptr<Policy> outside) {
  outside_ = std::move(outside);
}

double ValueIterationPolicy::q_at(std::size_t i, std::size_t a) {
  const ValueIterationSolution& sol = *solution_;
  if (!sol.q.empty()) return sol.q[i * sol.actions + a];
  // Q from the model's transitions and V (for the average reward, r + P h: gamma 1).
  const std::size_t side = static_cast<std::size_t>(sol.cap) + 1;
  box_state_.resize(sol.dim);
  decode(i, sol.dim, side, box_state_);
  model_->transitions(box_state_, a, scratch_);
  const double q = scratch_.reward - detail::lost_job_penalty(scratch_, sol.lost_charges);
  const double gamma = std::isnan(sol.gain) ? sol.gamma : 1.0;
  double next = 0;
  for (std::size_t j = 0; j < scratch_.size(); ++j) {
    next +=
        scratch_.prob[j] * sol.v[sol.index(State(scratch_.states.data() + j * sol.dim, sol.dim))];
  }
  return q + gamma * next;
}

ParamMap ValueIterationPolicy::params() const {
  const ValueIterationSolution& sol = *solution_;
  ParamMap p{{"cap", std::to_string(sol.cap)},
             {"lost_jobs", sol.lost_charges.empty() ? "block" : "charge"},
             {"non_idling", non_idling_ == NonIdling::kOff    ? "off"
                            : non_idling_ == NonIdling::kEdge ? "edge"
                                                              : "everywhere"},
             {"outside", outside_ ? outside_->name() : "nearest"}};
  if (!std::isnan(sol.gain)) {
    p.insert({{"average", "true"}, {"objective", "average"}, {"gain", format_double(sol.gain)}});
  } else {
    p.insert({{"average", "false"},
              {"objective", "discounted"},
              {"gamma", format_double(sol.gamma)},
              {"error_bound", format_double(sol.error_bound)}});
  }
  return p;
}

Decision ValueIterationPolicy::decide(State s, Rng& plan_rng, Rng& action_rng) {
  if (outside_) {
    const double cap = static_cast<double>(solution_->cap);
    if (std::any_of(s.begin(), s.end(), [&](double x) { return x > cap; })) {
      return outside_->decide(s, plan_rng, action_rng);
    }
  }
  Decision d;
  const std::size_t i = solution_->nearest_index(s);
  d.action = solution_->policy[i];
  if (non_idling_ == NonIdling::kOff) return d;
  if (non_idling_ == NonIdling::kEdge) {
    const double edge = static_cast<double>(solution_->cap);
    if (std::none_of(s.begin(), s.end(), [&](double x) { return x >= edge; })) return d;
  }
  if (wasted_servers(*model_->queueing(), s, d.action) == 0) return d;
  std::size_t fewest = SIZE_MAX;
  for (std::size_t a = 0; a < solution_->actions; ++a) {
    fewest = std::min(fewest, wasted_servers(*model_->queueing(), s, a));
  }
  double best = -INFINITY;
  bool found = false;
  for (std::size_t a = 0; a < solution_->actions; ++a) {
    if (wasted_servers(*model_->queueing(), s, a) != fewest) continue;
    const double q = q_at(i, a);
    if (!found || q > best + 1e-12 * std::max(1.0, std::fabs(best))) {
      found = true;
      best = q;
      d.action = a;
    }
  }
  return d;
}

std::unique_ptr<Policy> ValueIterationPolicy::clone() const {
  return std::make_unique<ValueIterationPolicy>(*this);
}

}  // namespace stablerl
