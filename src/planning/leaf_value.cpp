#include "stablerl/planning/leaf_value.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

class FrozenLeaf final : public LeafValue {
 public:
  FrozenLeaf(const Model& model, double gamma) : model_(model), gamma_(gamma) {}
  std::string kind() const override { return "frozen"; }
  double value(State s, Rng&) override { return model_.max_reward(s) / (1.0 - gamma_); }
  ParamMap params() const override { return {{"leaf", "frozen"}}; }
  std::unique_ptr<LeafValue> clone() const override {
    return std::make_unique<FrozenLeaf>(model_, gamma_);
  }

 private:
  const Model& model_;
  double gamma_;
};

// Whether the model's reward is -sum_k c_k s_k (checked at 0 and at each unit vector, where a
// bounded 1/(1 + c.s) or any other reward differs), which gives the fluid leaf its closed form.
bool linear_holding_reward(const Model& model) {
  const QueueingModel* q = model.queueing();
  if (!q || model.reward_bounds().bounded() || q->num_classes() != model.dim()) return false;
  std::vector<double> s(model.dim(), 0.0);
  if (model.reward(s, 0) != 0.0) return false;
  for (std::size_t k = 0; k < s.size(); ++k) {
    s[k] = 1;
    const double r = model.reward(s, 0), c = q->holding_cost(k);
    s[k] = 0;
    if (std::fabs(r + c) > 1e-12 * std::max(1.0, std::fabs(c))) return false;
  }
  return true;
}

class FluidLeaf final : public LeafValue {
 public:
  FluidLeaf(const Model& model, double gamma)
      : model_(model), gamma_(gamma), linear_(linear_holding_reward(model)) {
    // Beyond T steps the discounted weight left is below 1e-6 of the total; the tail is
    // charged at the reward reached (the frozen leaf from there).
    horizon_ =
        static_cast<std::size_t>(std::min(1e5, std::ceil(std::log(1e-6) / std::log(gamma_))));
    if (linear_) {
      const QueueingModel& q = *model.queueing();
      for (std::size_t k = 0; k < model.dim(); ++k) cost_.push_back(q.holding_cost(k));
    }
  }
  std::string kind() const override { return "fluid"; }
  double value(State s, Rng&) override {
    const std::size_t d = model_.dim();
    drift_.assign(d, 0.0);
    double best = -INFINITY;
    for (std::size_t a = 0; a < model_.num_actions(); ++a) {
      if (!model_.transitions(s, a, tr_)) {
        throw Error("leaf", "fluid", "a model with explicit transitions at every state");
      }
      std::fill(drift_.begin(), drift_.end(), 0.0);
      for (std::size_t i = 0; i < tr_.size(); ++i) {
        for (std::size_t k = 0; k < d; ++k)
          drift_[k] += tr_.prob[i] * (tr_.states[i * d + k] - s[k]);
      }
      best = std::max(best, linear_ ? linear_value(s) : summed_value(s, a));
    }
    return best;
  }
  ParamMap params() const override {
    return {{"leaf", "fluid"}, {"fluid_form", linear_ ? "closed" : "summed"}};
  }
  std::unique_ptr<LeafValue> clone() const override {
    return std::make_unique<FluidLeaf>(model_, gamma_);
  }

 private:
  double linear_value(State s) const {
    double v = 0;
    for (std::size_t k = 0; k < s.size(); ++k) {
      v -= cost_[k] * fluid_discounted_sum(s[k], drift_[k], gamma_);
    }
    return v;
  }
  double summed_value(State s, std::size_t a) {
    path_.assign(s.begin(), s.end());
    double v = 0, weight = 1;
    for (std::size_t t = 0; t <= horizon_; ++t) {
      for (std::size_t k = 0; k < s.size(); ++k) {
        path_[k] = std::max(0.0, s[k] + drift_[k] * static_cast<double>(t));
      }
      const double r = model_.reward(path_, a);
      v += weight * (t == horizon_ ? r / (1.0 - gamma_) : r);
      weight *= gamma_;
    }
    return v;
  }

  const Model& model_;
  double gamma_;
  bool linear_;
  std::size_t horizon_;
  std::vector<double> cost_, drift_, path_;
  Transitions tr_;
};

}  // namespace

double fluid_discounted_sum(double x, double d, double gamma) {
  const double g = 1.0 - gamma;
  if (x <= 0 && d <= 0) return 0.0;
  if (d >= 0) return x / g + d * gamma / (g * g);
  // Terms t = 0 .. n - 1 are positive, n = ceil(x / |d|).
  const double n = std::ceil(x / -d);
  const double gn = std::pow(gamma, n), gn1 = std::pow(gamma, n - 1);
  const double s0 = (1.0 - gn) / g;                                    // sum gamma^t
  const double s1 = gamma * (1.0 - n * gn1 + (n - 1) * gn) / (g * g);  // sum t gamma^t
  return std::max(0.0, x * s0 + d * s1);
}

RolloutLeaf::RolloutLeaf(const Model& model, std::unique_ptr<Policy> base, std::int64_t steps,
                         std::int64_t count, double gamma)
    : model_(model), base_(std::move(base)), steps_(steps), count_(count), gamma_(gamma) {
  cur_.resize(model.dim());
  next_.resize(model.dim());
}

double RolloutLeaf::value(State s, Rng& rng) {
  double total = 0;
  double reward = 0;
  for (std::int64_t r = 0; r < count_; ++r) {
    std::copy(s.begin(), s.end(), cur_.begin());
    double weight = 1, ret = 0;
    for (std::int64_t t = 0; t < steps_; ++t) {
      const std::size_t a = base_->decide(cur_, rng, rng).action;
      model_.sample(cur_, a, 1, rng, next_, std::span<double>(&reward, 1));
      ret += weight * reward;
      weight *= gamma_;
      cur_.swap(next_);
    }
    total += ret;
  }
  return total / static_cast<double>(count_);
}

double RolloutLeaf::tail_bound(State s) const {
  const double tail = std::pow(gamma_, static_cast<double>(steps_)) / (1.0 - gamma_);
  const RewardBounds b = model_.reward_bounds();
  if (b.bounded()) return tail * std::max(std::fabs(b.lo), std::fabs(b.hi));
  const QueueingModel* q = model_.queueing();
  const std::optional<StepBounds> sb = model_.step_bounds();
  if (!q || !sb) return INFINITY;
  double nu = 0, cmax = 0;
  for (std::size_t k = 0; k < model_.dim(); ++k) {
    nu += std::max(sb->up[k], sb->down[k]);
    cmax = std::max(cmax, std::fabs(q->holding_cost(k)));
  }
  const double l = static_cast<double>(steps_);
  return tail * cmax * (l1_norm(s) + l * nu + nu * gamma_ / (1.0 - gamma_));
}

ParamMap RolloutLeaf::params() const {
  return {{"leaf", "rollout"},
          {"rollout_policy", base_->name()},
          {"rollout_steps", std::to_string(steps_)},
          {"rollout_count", std::to_string(count_)}};
}

std::unique_ptr<LeafValue> RolloutLeaf::clone() const {
  return std::make_unique<RolloutLeaf>(model_, base_->clone(), steps_, count_, gamma_);
}

ParamSchema leaf_params() {
  return ParamSchema{
      ParamDef("leaf", ParamType::kChoice)
          .choices({"zero", "frozen", "fluid", "rollout"})
          .def(std::string("zero"))
          .doc("oracle leaf value V-hat: zero (the paper's experiments), frozen (R(s) / (1 - "
               "gamma)), fluid (the mean-drift path's discounted reward) or rollout (a base "
               "policy's discounted reward over rollout_steps)"),
      ParamDef("rollout_policy", ParamType::kString)
          .def(std::string("maxweight"))
          .policy_spec({}, false)
          .doc("leaf=rollout: the base policy simulated from each leaf (one that does not plan)"),
      ParamDef("rollout_steps", ParamType::kInt)
          .def(std::int64_t{200})
          .range(1, 1e7)
          .doc("leaf=rollout: steps L of each rollout (truncation error ~ gamma^L)"),
      ParamDef("rollout_count", ParamType::kInt)
          .def(std::int64_t{1})
          .range(1, 1e6)
          .doc("leaf=rollout: rollouts averaged per leaf")};
}

std::shared_ptr<const LeafValue> make_leaf(const Model& model, const Params& p, double gamma) {
  const std::string kind = p.text("leaf");
  if (kind == "zero") return nullptr;
  if (!model.deterministic_reward()) {
    throw Error("leaf", kind,
                fmt::format("zero on model '{}', whose reward is random (the analytic and "
                            "rollout leaves need R(s, a))",
                            model.name()));
  }
  if (kind == "frozen") return std::make_shared<FrozenLeaf>(model, gamma);
  if (kind == "fluid") {
    if (!model.has_transitions()) {
      throw Error("leaf", kind,
                  fmt::format("zero, frozen or rollout on model '{}', which has no explicit "
                              "transitions to take the mean drift from",
                              model.name()));
    }
    return std::make_shared<FluidLeaf>(model, gamma);
  }
  return std::make_shared<RolloutLeaf>(model, make_base_policy(model, p.text("rollout_policy")),
                                       p.integer("rollout_steps"), p.integer("rollout_count"),
                                       gamma);
}

std::unique_ptr<Policy> make_base_policy(const Model& model, const std::string& spec) {
  const ResolvedPolicy r = policy_registry().resolve(model, parse_component_spec(spec, "policy"));
  if (r.samples_per_decision > 0) {
    throw Error("rollout_policy", spec,
                "a policy that does not plan (a rule such as maxweight, lbfs or cmu, or a "
                "solved value-iteration policy)");
  }
  return r.build(model, {});
}

}  // namespace stablerl
