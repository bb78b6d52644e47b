#include "stablerl/planning/adaptive_policy.hpp"

#include <fmt/format.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/theory.hpp"
#include "stablerl/planning/boltzmann.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl {

DeltaSchedule parse_delta_schedule(std::string_view field, std::string_view text) {
  if (text == "theory") return DeltaSchedule::kTheory;
  if (text == "capped") return DeltaSchedule::kCapped;
  throw Error(std::string(field), std::string(text), "theory or capped");
}

ParamSchema AdaptivePolicy::schema() {
  const AdaptiveConfig d;
  return {ParamDef("oracle", ParamType::kChoice)
              .choices({"vanilla", "grid"})
              .def(d.oracle)
              .doc("the oracle whose C and H the schedule sets"),
          ParamDef("schedule", ParamType::kChoice)
              .choices({"theory", "capped"})
              .def(std::string(d.schedule == DeltaSchedule::kTheory ? "theory" : "capped"))
              .doc("theory: Lemma 1/2's H and C; capped: H = min(H_max, log_gamma delta), "
                   "C = min(C_max, c0 / delta^2 ln(1/delta))"),
          ParamDef("delta0", ParamType::kDouble)
              .def(d.delta0)
              .range(0, 1, true, false)
              .doc("initial delta in (0, 1]"),
          ParamDef("H_max", ParamType::kInt).def(d.h_max).at_least(1).doc("capped: largest H"),
          ParamDef("C_max", ParamType::kInt).def(d.c_max).at_least(1).doc("capped: largest C"),
          ParamDef("c0", ParamType::kDouble)
              .def(d.c0)
              .range(0, INFINITY, true, true)
              .doc("capped: C = c0 / delta^2 ln(1 / delta)"),
          ParamDef("tau_scale", ParamType::kDouble)
              .def(d.tau_scale)
              .range(0, INFINITY, true, true)
              .doc("tau = tau_scale sqrt(delta)"),
          gamma_param(),
          eps_param().doc("grid spacing under the capped schedule (grid oracle)"),
          ParamDef("zeta", ParamType::kDouble)
              .def(d.zeta)
              .range(0, INFINITY, true, true)
              .doc("theory schedule, grid oracle: Lipschitz constant of V*"),
          draw_leaves_param()};
}

AdaptiveConfig AdaptiveConfig::from(const Params& p, double budget) {
  AdaptiveConfig c;
  c.oracle = p.text("oracle");
  c.schedule = parse_delta_schedule("schedule", p.text("schedule"));
  c.delta0 = p.real("delta0");
  c.h_max = p.integer("H_max");
  c.c_max = p.integer("C_max");
  c.c0 = p.real("c0");
  c.tau_scale = p.real("tau_scale");
  c.gamma = p.real("gamma");
  c.eps = p.real("eps");
  c.zeta = p.real("zeta");
  c.draw_leaves = p.flag("draw_leaves");
  c.budget = budget;
  return c;
}

void AdaptiveConfig::validate() const {
  static const ParamSchema s = AdaptivePolicy::schema();
  s["oracle"].check(ParamValue{oracle}, "oracle");
  s["delta0"].check(delta0);
  s["H_max"].check(h_max);
  s["C_max"].check(c_max);
  s["c0"].check(c0);
  s["tau_scale"].check(tau_scale);
  s["gamma"].check(gamma);
  s["eps"].check(eps);
  s["zeta"].check(zeta);
  require_in("budget", budget, 1.0, INFINITY, false, true);
}

AdaptivePolicy::AdaptivePolicy(const Model& model, AdaptiveConfig config)
    : model_(model), config_(std::move(config)) {
  config_.validate();
  delta_ = config_.delta0;
  if (config_.schedule == DeltaSchedule::kTheory && !model.reward_bounds().bounded()) {
    throw Error("schedule", "theory",
                "a model with a bounded reward (Lemma 1 needs V_max); use --reward bounded or "
                "--schedule capped");
  }
}

bool AdaptivePolicy::halves(std::uint64_t t, double norm) {
  if (t == 0) return false;
  const double l = std::log(static_cast<double>(t));
  return norm >= l * l;
}

ScheduledParams AdaptivePolicy::schedule(double delta) const {
  ScheduledParams p{};
  p.delta = delta;
  p.tau = config_.tau_scale * std::sqrt(delta);
  p.eps = config_.eps;
  // At delta = 1 the formulas give H = 0 and C = 0: one step of look-ahead and one sample is
  // the least an oracle can do.
  const double h_real = delta < 1 ? std::ceil(std::log(delta) / std::log(config_.gamma)) : 1.0;
  if (config_.schedule == DeltaSchedule::kCapped) {
    const double c_real =
        delta < 1 ? std::ceil(config_.c0 / (delta * delta) * std::log(1 / delta)) : 1.0;
    p.depth = static_cast<std::int64_t>(std::min<double>(config_.h_max, std::max(1.0, h_real)));
    p.width = static_cast<std::int64_t>(std::min<double>(config_.c_max, std::max(1.0, c_real)));
    return p;
  }
  const auto actions = static_cast<std::int64_t>(model_.num_actions());
  const double d = delta < 1 ? delta : 0.999999;  // Lemma 1 needs delta < 1
  const theory::Lemma1 l1 =
      theory::lemma1(config_.gamma, d, actions, model_.reward_bounds().r_max());
  p.depth = l1.horizon;
  if (config_.oracle == "vanilla") {
    p.width = static_cast<std::int64_t>(std::min(9e18, std::ceil(l1.width)));
  } else {
    const theory::Lemma2 l2 =
        theory::lemma2(l1, config_.zeta, model_.increment_bound().value_or(1.0),
                       static_cast<std::int64_t>(model_.dim()));
    p.eps = l2.eps;
    p.width = static_cast<std::int64_t>(std::min(9e18, std::ceil(l2.width)));
  }
  return p;
}

double AdaptivePolicy::samples_at(const ScheduledParams& p) const {
  const bool skip = model_.deterministic_reward() && !config_.draw_leaves;
  const double vanilla =
      theory::vanilla_samples(static_cast<double>(model_.num_actions()),
                              static_cast<double>(p.width), p.depth - (skip ? 1 : 0));
  if (config_.oracle == "vanilla") return vanilla;
  return std::min(vanilla,
                  GridOracle::sample_bound(model_, p.width, p.depth, p.eps, config_.draw_leaves));
}

double AdaptivePolicy::expected_samples_per_decision() const {
  return samples_at(schedule(config_.delta0 / 2));
}

double AdaptivePolicy::memory_at(const ScheduledParams& p) const {
  if (config_.oracle == "vanilla") {
    const double d = static_cast<double>(model_.dim());
    return static_cast<double>(p.depth) *
               (static_cast<double>(p.width) * (d + 1) +
                static_cast<double>(model_.num_actions())) *
               8 +
           1024;
  }
  return GridOracle::memory_bound(model_, p.width, p.depth, p.eps, config_.draw_leaves,
                                  GridOracleConfig{}.max_nodes);
}

double AdaptivePolicy::memory_bound() const {
  // Halvings past the budget are never taken, and delta underflows after ~1075 of them.
  double most = 0, delta = config_.delta0;
  for (int k = 0; k < 1100 && delta > 0; ++k, delta /= 2) {
    const ScheduledParams p = schedule(delta);
    if (k > 0 && samples_at(p) > config_.budget) break;
    most = std::max(most, memory_at(p));
  }
  return most;
}

Oracle& AdaptivePolicy::oracle_for(const ScheduledParams& p) {
  if (!oracle_ || p.width != oracle_params_.width || p.depth != oracle_params_.depth ||
      p.eps != oracle_params_.eps) {
    oracle_.reset();  // free the old tables before the new ones grow
    if (config_.oracle == "vanilla") {
      oracle_ = std::make_unique<SparseSamplingOracle>(
          model_, SparseSamplingConfig{p.width, p.depth, config_.gamma, config_.draw_leaves});
    } else {
      oracle_ = std::make_unique<GridOracle>(
          model_, GridOracleConfig{p.width, p.depth, config_.gamma, p.eps, config_.draw_leaves});
    }
    oracle_->set_stop_flag(stop_);
    oracle_->set_sample_limit(config_.budget);
    oracle_->set_memory_limit(config_.memory);
    oracle_params_ = p;
  }
  return *oracle_;
}

Decision AdaptivePolicy::decide(State s, Rng& plan_rng, Rng& action_rng) {
  const ScheduledParams p = schedule(delta_);
  if (samples_at(p) > config_.budget) {
    // Only delta0 itself can get here (later halvings are checked before they are taken).
    throw Error("budget", format_double(config_.budget),
                fmt::format("at least the {:.3g} samples per decision that delta = {} needs",
                            samples_at(p), delta_));
  }
  const OracleEstimate& est = oracle_for(p).estimate(s, plan_rng);
  Decision d;
  d.action = sample_boltzmann(est.q, p.tau, action_rng);
  d.samples = est.samples;
  d.states = est.distinct_states;
  d.columns[0] = p.delta;
  d.columns[1] = p.tau;
  d.columns[2] = static_cast<double>(p.width);
  d.columns[3] = static_cast<double>(p.depth);
  if (halves(t_, model_.norm(s))) {
    if (samples_at(schedule(delta_ / 2)) <= config_.budget) {
      delta_ /= 2;
      halved_at_.push_back(t_);
    } else {
      ++blocked_;
    }
  }
  ++t_;
  return d;
}

void AdaptivePolicy::set_stop_flag(const std::atomic<bool>* stop) {
  stop_ = stop;
  if (oracle_) oracle_->set_stop_flag(stop);
}

std::vector<std::string> AdaptivePolicy::step_columns() const {
  return {"delta", "tau", "C", "H"};
}

PolicyReport AdaptivePolicy::report() const {
  PolicyReport r;
  r.section = "adaptive";
  r.figures = {{"final_delta", delta_},
               {"halvings", static_cast<double>(halved_at_.size())},
               {"blocked_halvings", static_cast<double>(blocked_)}};
  r.events = {{"halved_at", halved_at_}};
  return r;
}

ParamMap AdaptivePolicy::params() const {
  return {{"oracle", config_.oracle},
          {"schedule", config_.schedule == DeltaSchedule::kTheory ? "theory" : "capped"},
          {"delta0", format_double(config_.delta0)},
          {"H_max", std::to_string(config_.h_max)},
          {"C_max", std::to_string(config_.c_max)},
          {"c0", format_double(config_.c0)},
          {"tau_scale", format_double(config_.tau_scale)},
          {"gamma", format_double(config_.gamma)},
          {"eps", format_double(config_.eps)},
          {"zeta", format_double(config_.zeta)},
          {"draw_leaves", config_.draw_leaves ? "true" : "false"},
          {"budget", format_double(config_.budget)}};
}

std::unique_ptr<Policy> AdaptivePolicy::clone() const {
  return std::make_unique<AdaptivePolicy>(model_, config_);
}

}  // namespace stablerl
