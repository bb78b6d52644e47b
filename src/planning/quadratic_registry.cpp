// Registry entries of the quadratic policies: quadratic (coefficients given) and policy-search
// (coefficients trained before the run).

#include <fmt/format.h>

#include <cmath>

#include "registry_parts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/quadratic_policy.hpp"

namespace stablerl::detail {
namespace {

std::optional<std::string> needs_transitions(const Model& m) {
  if (m.has_transitions()) return std::nullopt;
  return "needs a model with explicit transitions (the expectation of h over the next state "
         "is exact)";
}

// h = sum_k c_k q_k^2 on queueing models (MaxWeight's quadratic weighted by the holding
// costs), sum_k s_k^2 elsewhere.
QuadraticValue cost_quadratic(const Model& m) {
  std::vector<double> w(m.dim(), 1.0);
  if (const QueueingModel* q = m.queueing(); q && q->num_classes() == m.dim()) {
    for (std::size_t k = 0; k < w.size(); ++k) w[k] = q->holding_cost(k);
  }
  return QuadraticValue::diagonal(w);
}

ParamDef coefficients_param(const std::string& what) {
  return ParamDef("coefficients", ParamType::kDoubleList)
      .derived()
      .doc(what +
           ": h's d linear coefficients, then the d (d + 1) / 2 of the upper triangle of B row "
           "by row, h(s) = a.s + sum_{i <= j} B_ij s_i s_j (default: sum_k c_k s_k^2)");
}

std::unique_ptr<Policy> make_quadratic(const Model& m, const Params& p, const PolicyContext&) {
  QuadraticValue h = cost_quadratic(m);
  if (p.has("coefficients")) {
    const std::vector<double>& c = p.list("coefficients");
    if (c.size() != QuadraticValue::num_coefficients(m.dim())) {
      throw Error("coefficients", std::to_string(c.size()) + " values",
                  fmt::format("{} for {} (state dimension {}): {} linear, then {} of B's "
                              "upper triangle",
                              QuadraticValue::num_coefficients(m.dim()), m.name(), m.dim(), m.dim(),
                              m.dim() * (m.dim() + 1) / 2));
    }
    h = QuadraticValue::from_coefficients(m.dim(), c);
  }
  auto view = work_conserving_view(m, p);
  ParamMap recorded = p.texts();
  recorded["coefficients"] = format_double_list(h.coefficients());
  recorded["work_conserving"] = view ? "on" : "off";
  return std::make_unique<QuadraticPolicy>(m, std::move(h), "quadratic", std::move(recorded),
                                           std::move(view));
}

std::unique_ptr<Policy> make_search(const std::string& name, const Model& m, const Params& p) {
  PolicySearchConfig c;
  c.rounds = p.integer("rounds");
  c.population = p.integer("population");
  c.train_steps = p.count("train_steps");
  c.seed = p.count("train_seed");
  c.spread = p.real("spread");
  QuadraticValue start = cost_quadratic(m);
  if (p.has("coefficients")) {
    const std::vector<double>& given = p.list("coefficients");
    if (given.size() != QuadraticValue::num_coefficients(m.dim())) {
      throw Error("coefficients", std::to_string(given.size()) + " values",
                  fmt::format("{} for {} (state dimension {})",
                              QuadraticValue::num_coefficients(m.dim()), m.name(), m.dim()));
    }
    start = QuadraticValue::from_coefficients(m.dim(), given);
  }
  auto view = work_conserving_view(m, p);
  PolicySearchResult r = search_quadratic(m, start, c, view);
  ParamMap recorded = p.texts();
  recorded["coefficients"] = format_double_list(start.coefficients());
  recorded["work_conserving"] = view ? "on" : "off";
  recorded["trained_coefficients"] = format_double_list(r.value.coefficients());
  recorded["train_start_reward"] = format_double(r.start_reward);
  recorded["train_final_reward"] = format_double(r.final_reward);
  recorded["train_evaluations"] = std::to_string(r.evaluations);
  return std::make_unique<QuadraticPolicy>(m, std::move(r.value), name, std::move(recorded),
                                           std::move(view));
}

}  // namespace

void add_quadratic_policies(PolicyRegistry& r) {
  r.add({"quadratic",
         "greedy in a quadratic h of the state: argmin_a E[h(s') | s, a] over the exact "
         "transitions (h = sum q_k^2 / 2 is MaxWeight's drift, a linear h an index rule)",
         ParamSchema{coefficients_param("quadratic"), work_conserving_param()},
         "",
         needs_transitions,
         {},
         make_quadratic});
  const PolicySearchConfig d;
  const ParamSchema search_params{
      coefficients_param("policy-search: the start of the search"),
      work_conserving_param(),
      ParamDef("rounds", ParamType::kInt)
          .def(d.rounds)
          .range(1, 1000)
          .doc("policy-search: rounds of the cross-entropy method"),
      ParamDef("population", ParamType::kInt)
          .def(d.population)
          .range(5, 10000)
          .doc("policy-search: candidates per round (the best fifth refits the Gaussian)"),
      ParamDef("train_steps", ParamType::kUInt)
          .def(std::to_string(d.train_steps))
          .doc("policy-search: steps each candidate is simulated for (after a warm-up of a "
               "tenth); the validation runs 4 times as long"),
      ParamDef("train_seed", ParamType::kUInt)
          .def(std::to_string(d.seed))
          .doc("policy-search: the streams of the search"),
      ParamDef("spread", ParamType::kDouble)
          .def(d.spread)
          .open_range(0, 100)
          .doc("policy-search: the initial standard deviation of each coefficient, relative "
               "to the start's scale")};
  for (const std::string name : {"policy-search", "planner"}) {
    r.add({name,
           name == "planner"
               ? "the recommended policy for queueing networks: policy-search with its defaults "
                 "(a quadratic h trained before the run by the cross-entropy method, then "
                 "greedy in it, work-conserving on networks); every parameter can be set"
               : "the quadratic policy whose coefficients a cross-entropy search finds by "
                 "simulating candidates on common streams before the run (never worse than its "
                 "start on the search's validation stream)",
           search_params,
           "",
           needs_transitions,
           {},
           [name](const Model& m, const Params& p, const PolicyContext&) {
             return make_search(name, m, p);
           }});
  }
}

}  // namespace stablerl::detail
