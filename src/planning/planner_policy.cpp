#include "stablerl/planning/planner_policy.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/boltzmann.hpp"

namespace stablerl {

PlannerPolicy::PlannerPolicy(std::unique_ptr<Oracle> oracle, double tau,
                             std::shared_ptr<const WorkConservingModel> view)
    : oracle_(std::move(oracle)), tau_(tau), view_(std::move(view)) {
  validate_tau(tau);
}

std::string PlannerPolicy::name() const {
  if (!name_.empty()) return name_;
  std::string base = oracle_->kind() == "grid" ? "grid-sparse-sampling" : "sparse-sampling";
  return tau_ == 0 ? "greedy-" + base : base;
}

ParamMap PlannerPolicy::params() const {
  ParamMap m = oracle_->params();
  m["tau"] = format_double(tau_);
  m["work_conserving"] = view_ ? "on" : "off";
  if (tau_ > 0 || relative_) m["temperature"] = relative_ ? "relative" : "absolute";
  return m;
}

Decision PlannerPolicy::decide(State s, Rng& plan_rng, Rng& action_rng) {
  const OracleEstimate& est = oracle_->estimate(s, plan_rng);
  double tau = tau_;
  if (relative_ && tau > 0) {
    const auto [lo, hi] = std::minmax_element(est.q.begin(), est.q.end());
    tau = std::isinf(tau) ? tau : tau * (*hi - *lo);
  }
  std::size_t a = sample_boltzmann(est.q, tau, action_rng);
  if (view_) a = view_->effective(s, a);
  return {a, est.samples, est.distinct_states};
}

PolicyReport lookahead_report(const Model& model, double gamma, double events) {
  const QueueingModel* q = model.queueing();
  const double per_time = q ? q->time_scale() : 1.0;
  PolicyReport r;
  r.section = "lookahead";
  r.figures = {{"gamma", gamma},
               {"events", events},
               {"events_per_time", per_time},
               {"time", events / per_time},
               {"discount_horizon_time", 1.0 / ((1.0 - gamma) * per_time)}};
  return r;
}

PolicyReport PlannerPolicy::report() const {
  const ParamMap p = oracle_->params();
  return lookahead_report(oracle_->model(), std::stod(p.at("gamma")), std::stod(p.at("H")));
}

std::unique_ptr<Policy> PlannerPolicy::clone() const {
  auto oracle = oracle_->clone();
  oracle->set_sample_limit(oracle_->sample_limit());
  auto copy = std::make_unique<PlannerPolicy>(std::move(oracle), tau_, view_);
  copy->set_relative_temperature(relative_);
  copy->set_name(name_);
  return copy;
}

}  // namespace stablerl
