#include "stablerl/planning/quadratic_policy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "server_greedy.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {

double QuadraticValue::operator()(State s) const {
  const std::size_t d = linear.size();
  double v = 0;
  std::size_t k = 0;
  for (std::size_t i = 0; i < d; ++i) {
    v += linear[i] * s[i];
    double row = 0;
    for (std::size_t j = i; j < d; ++j) row += quadratic[k++] * s[j];
    v += row * s[i];
  }
  return v;
}

std::vector<double> QuadraticValue::coefficients() const {
  std::vector<double> c = linear;
  c.insert(c.end(), quadratic.begin(), quadratic.end());
  return c;
}

QuadraticValue QuadraticValue::from_coefficients(std::size_t d, const std::vector<double>& c) {
  if (c.size() != num_coefficients(d)) {
    throw Error("coefficients", std::to_string(c.size()) + " values",
                fmt::format("{} for a {}-dimensional state: {} linear, then the {} of the upper "
                            "triangle of B row by row",
                            num_coefficients(d), d, d, d * (d + 1) / 2));
  }
  QuadraticValue h;
  h.linear.assign(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(d));
  h.quadratic.assign(c.begin() + static_cast<std::ptrdiff_t>(d), c.end());
  return h;
}

QuadraticValue QuadraticValue::diagonal(const std::vector<double>& w) {
  const std::size_t d = w.size();
  QuadraticValue h;
  h.linear.assign(d, 0.0);
  h.quadratic.assign(d * (d + 1) / 2, 0.0);
  std::size_t k = 0;
  for (std::size_t i = 0; i < d; ++i) {
    h.quadratic[k] = w[i];
    k += d - i;
  }
  return h;
}

namespace {

// Throws naming `field` unless h has the model's dimension and a full upper triangle.
void check_shape(const QuadraticValue& h, const Model& model, const char* field) {
  if (h.dim() != model.dim() ||
      h.quadratic.size() != QuadraticValue::num_coefficients(h.dim()) - h.dim()) {
    throw Error(
        field, std::to_string(h.coefficients().size()) + " values",
        fmt::format("{} for {} (state dimension {})", QuadraticValue::num_coefficients(model.dim()),
                    model.name(), model.dim()));
  }
}

}  // namespace

QuadraticPolicy::QuadraticPolicy(const Model& model, QuadraticValue h, std::string name,
                                 ParamMap params, std::shared_ptr<const WorkConservingModel> view,
                                 std::optional<OutsideValue> outside, GreedyMethod method)
    : model_(model),
      view_(std::move(view)),
      h_(std::move(h)),
      outside_(std::move(outside)),
      name_(std::move(name)),
      params_(std::move(params)),
      method_(method) {
  if (method_ != GreedyMethod::kOutcomes) {
    if (auto g = ServerGreedy::make(model_)) closed_form_ = std::make_unique<ServerGreedy>(*g);
  }
  if (method_ == GreedyMethod::kClosedForm && !closed_form_) {
    throw Error("greedy", "closed-form",
                "auto or outcomes on " + model_.name() +
                    " (the closed form needs one event per step, no buffer cap and one server "
                    "per class)");
  }
  // What was used, recorded resolved (auto is never what ran).
  if (params_.count("greedy")) {
    params_["greedy"] =
        greedy_method_name(closed_form_ ? GreedyMethod::kClosedForm : GreedyMethod::kOutcomes);
  }
  if (!model_.has_transitions()) {
    throw Error("model", model_.name(),
                "a model with explicit transitions (for the exact "
                "expectation of h over the next state)");
  }
  if (view_ && (view_->dim() != model_.dim() || view_->num_actions() != model_.num_actions())) {
    throw Error("view", view_->name(), "a work-conserving view of " + model_.name());
  }
  check_shape(h_, model_, "coefficients");
  if (outside_) {
    check_shape(outside_->h, model_, "outside");
    if (!(outside_->level >= 0)) {
      throw Error("outside_level", format_double(outside_->level), "a number >= 0");
    }
  }
}

QuadraticPolicy::~QuadraticPolicy() = default;

std::size_t QuadraticPolicy::act(State s) {
  const std::size_t d = model_.dim();
  seen_.clear();
  chosen_.clear();
  const QuadraticValue& h = outside_ && l1_norm(s) > outside_->level ? outside_->h : h_;
  if (closed_form_) return closed_form_->act(h, s, view_.get());
  // The view's mapping of every action at s at once, where it has one.
  const std::span<const std::uint32_t> row =
      view_ ? view_->effective_actions(s) : std::span<const std::uint32_t>();
  const auto carried_of = [&](std::size_t a) -> std::size_t {
    if (!row.empty()) return row[a];
    return view_ ? view_->effective(s, a) : a;
  };
  std::size_t best = carried_of(0);  // where no value is below infinity
  double best_value = INFINITY;
  const double h_at_s = h(s);
  for (std::size_t a = 0; a < model_.num_actions(); ++a) {
    // On the work-conserving view, actions carried out alike are one action: value it once,
    // by the model's transitions of the action carried out (what the view's would give).
    const std::size_t carried = carried_of(a);
    if (std::find(seen_.begin(), seen_.end(), carried) != seen_.end()) continue;
    seen_.push_back(carried);
    if (!model_.transitions(s, carried, scratch_)) {
      throw Error("model", model_.name(), "explicit transitions at every state the policy visits");
    }
    // Most entries of a uniformized network leave the state as it is (an idle service token,
    // "nothing happens"): their h is h(s), computed once (the same value, bit for bit).
    double expected = 0;
    for (std::size_t i = 0; i < scratch_.size(); ++i) {
      const double* next = scratch_.states.data() + i * d;
      const bool stays = std::equal(next, next + d, s.begin());
      expected += scratch_.prob[i] * (stays ? h_at_s : h(State(next, d)));
    }
    if (expected < best_value) {
      best_value = expected;
      best = carried;
      std::swap(scratch_, chosen_);  // kept for chosen_transitions()
    }
  }
  return best;
}

Decision QuadraticPolicy::decide(State s, Rng&, Rng&) {
  Decision d;
  d.action = act(s);
  return d;
}

std::unique_ptr<Policy> QuadraticPolicy::clone() const {
  return std::make_unique<QuadraticPolicy>(model_, h_, name_, params_, view_, outside_, method_);
}

std::optional<GreedyMethod> parse_greedy_method(std::string_view word) {
  if (word == "auto") return GreedyMethod::kAuto;
  if (word == "closed-form") return GreedyMethod::kClosedForm;
  if (word == "outcomes") return GreedyMethod::kOutcomes;
  return std::nullopt;
}

const char* greedy_method_name(GreedyMethod method) {
  switch (method) {
    case GreedyMethod::kOutcomes:
      return "outcomes";
    case GreedyMethod::kClosedForm:
      return "closed-form";
    case GreedyMethod::kAuto:
      break;
  }
  return "auto";
}

double quadratic_decision_cost(const Model& model, GreedyMethod method) {
  if (method != GreedyMethod::kOutcomes) {
    if (auto g = ServerGreedy::make(model)) return g->cost_per_decision();
  }
  std::vector<double> s(model.dim(), 1.0);
  if (!model.valid_state(s)) s = model.initial_state();
  Transitions t;
  double n = 0;
  for (std::size_t a = 0; a < model.num_actions(); ++a) {
    if (model.transitions(s, a, t)) n += static_cast<double>(t.size());
  }
  return std::max(1.0, n);
}

}  // namespace stablerl
