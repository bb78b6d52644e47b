// Registry entries of the quadratic policies: quadratic (coefficients given) and policy-search
// (coefficients trained before the run).

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "registry_parts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/quadratic_file.hpp"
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

// Coefficients given as `field` (text as written), checked against the model: the right
// count, and not all zero (no action would be preferred) nor so large that h overflows.
QuadraticValue checked_coefficients(const Model& m, const std::vector<double>& c,
                                    const std::string& field, const std::string& text) {
  if (c.size() != QuadraticValue::num_coefficients(m.dim())) {
    throw Error(field, text,
                fmt::format("{} values for {} (state dimension {}): {} linear, then the {} of "
                            "B's upper triangle row by row; {} given",
                            QuadraticValue::num_coefficients(m.dim()), m.name(), m.dim(), m.dim(),
                            m.dim() * (m.dim() + 1) / 2, c.size()));
  }
  double largest = 0;
  for (double v : c) largest = std::max(largest, std::fabs(v));
  // Up to 1e150: h stays finite for queues up to 1e75, and only ratios matter to the policy.
  if (!(largest > 0) || largest > 1e150) {
    throw Error(field, text,
                "coefficients of magnitude at most 1e150, not all zero (only their ratios "
                "matter: scale them down)");
  }
  return QuadraticValue::from_coefficients(m.dim(), c);
}

// The h the spec gives (coefficients) or the default.
QuadraticValue given_or_default(const Model& m, const Params& p) {
  if (!p.has("coefficients")) return cost_quadratic(m);
  return checked_coefficients(m, p.list("coefficients"), "coefficients",
                              p.texts().at("coefficients"));
}

// The outside h and its level, where the spec gives them (both or neither).
std::optional<OutsideValue> given_outside(const Model& m, const Params& p) {
  if (p.has("outside") != p.has("outside_level")) {
    const std::string given = p.has("outside") ? "outside" : "outside_level";
    throw Error(given, p.texts().at(given),
                "outside and outside_level together: the h used where ||s||_1 passes the level");
  }
  if (!p.has("outside")) return std::nullopt;
  return OutsideValue{
      checked_coefficients(m, p.list("outside"), "outside", p.texts().at("outside")),
      p.real("outside_level")};
}

ParamDef greedy_param() {
  return ParamDef("greedy", ParamType::kChoice)
      .choices({"auto", "closed-form", "outcomes"})
      .def(std::string("auto"))
      .doc(
          "how actions are valued: auto in closed form from h's gradient where that is exact "
          "(uniformized networks whose classes have one server each: each server's own "
          "argmin, O(d^2) a decision), else from every action's explicit transitions; "
          "closed-form: the closed form, refused where it is not exact; outcomes: from the "
          "transitions everywhere (the same decisions up to ties in value)");
}

// The schema's choices are parse_greedy_method's words.
GreedyMethod greedy_method(const Params& p) {
  return parse_greedy_method(p.text("greedy")).value_or(GreedyMethod::kAuto);
}

// The search's simulated steps (every candidate of every restart, then the start's and two
// finalists per restart validation runs of V = validation_steps, or 4 x T, each with its
// warm-up of a tenth, each validation_reruns times more), times the outcomes each step
// evaluates.
double search_work(const Params& p, double outcomes_per_step) {
  const double train = static_cast<double>(p.count("train_steps"));
  const double given = static_cast<double>(p.count("validation_steps"));
  const double restarts = static_cast<double>(p.integer("restarts"));
  const double candidates = restarts * static_cast<double>(p.integer("rounds")) *
                            static_cast<double>(p.integer("population"));
  const double validations =
      (1 + 2 * restarts) * (1 + static_cast<double>(p.integer("validation_reruns")));
  return 1.1 * (candidates * train + validations * (given > 0 ? given : 4 * train)) *
         outcomes_per_step;
}

// The search's settings as given (the registry's ranges checked, not the config's own rules).
PolicySearchConfig search_config(const Params& p) {
  PolicySearchConfig c;
  c.rounds = p.integer("rounds");
  c.population = p.integer("population");
  c.train_steps = p.count("train_steps");
  c.seed = p.count("train_seed");
  c.spread = p.real("spread");
  c.shadow = p.flag("shadow");
  c.fallback = p.flag("fallback");
  c.fallback_scale = p.real("fallback_scale");
  c.restarts = p.integer("restarts");
  c.validation_steps = p.count("validation_steps");
  c.validation_reruns = p.integer("validation_reruns");
  c.method = greedy_method(p);
  return c;
}

// Above this a search runs for hours even where decisions are in closed form (each simulated
// step then costs a few evaluations of h besides the step itself); refused before it starts,
// naming the sum and train_steps (a longer search can be run as several, on other
// train_seeds).
constexpr double kSearchWorkLimit = 1e11;

// Checked when the spec is resolved (validate_run, sweeps, experiments), before anything runs:
// the coefficients, one decision against the run's budget and the search against its limit.
double check_quadratic(const Model& m, const Params& p, const PolicyContext& c, bool search) {
  // A policy from a file trains nothing: the file is read (and checked) when it is resolved.
  if (const char* key = search ? "load" : "file"; p.has(key)) {
    (void)load_quadratic_policy(p.text(key), m, key);
    return 0;
  }
  (void)given_or_default(m, p);
  if (!search) (void)given_outside(m, p);
  const double per_decision = quadratic_decision_cost(m, greedy_method(p));
  if (per_decision > c.budget) {
    throw Error("budget", format_double(c.budget),
                fmt::format("at least the {} outcomes of the explicit transitions that one "
                            "decision of a quadratic policy evaluates on {}",
                            format_double(per_decision), m.name()));
  }
  if (search) {
    search_config(p).validate();
    const double work = search_work(p, per_decision);
    if (work > kSearchWorkLimit) {
      throw Error(
          "train_steps", p.texts().at("train_steps"),
          fmt::format("a search of at most {} outcome evaluations: (restarts x "
                      "rounds x population x train_steps + (1 + 2 restarts) x (1 "
                      "+ validation_reruns) x validation_steps (or 4 x train_steps when 0)) x "
                      "1.1, x {} outcomes per decision on {} is {:.3g}",
                      format_double(kSearchWorkLimit), format_double(per_decision), m.name(),
                      work));
    }
  }
  return 0;  // no generative-model samples: the expectation is exact
}

// A policy read from a file --save-policy wrote (`key`: file or load), as it was trained.
std::unique_ptr<Policy> make_loaded(const std::string& name, const std::string& key, const Model& m,
                                    const Params& p) {
  for (const char* other : {"coefficients", "outside", "outside_level"}) {
    if (p.has(other)) {
      throw Error(other, p.texts().at(other),
                  fmt::format("no {} with {} (the file holds the policy's h)", other, key));
    }
  }
  QuadraticPolicyFile f = load_quadratic_policy(p.text(key), m, key);
  ParamMap recorded = p.texts();
  recorded["coefficients"] = format_double_list(f.h.coefficients());
  recorded["work_conserving"] = f.work_conserving ? "on" : "off";
  recorded["trained_by"] = f.trained_by;
  if (f.outside) {
    recorded["outside"] = format_double_list(f.outside->h.coefficients());
    recorded["outside_level"] = format_double(f.outside->level);
  }
  auto view = f.work_conserving ? std::make_shared<const WorkConservingModel>(m) : nullptr;
  return std::make_unique<QuadraticPolicy>(m, std::move(f.h), name, std::move(recorded),
                                           std::move(view), std::move(f.outside), f.method);
}

std::unique_ptr<Policy> make_quadratic(const Model& m, const Params& p, const PolicyContext&) {
  if (p.has("file")) return make_loaded("quadratic", "file", m, p);
  QuadraticValue h = given_or_default(m, p);
  auto view = work_conserving_view(m, p);
  ParamMap recorded = p.texts();
  recorded["coefficients"] = format_double_list(h.coefficients());
  recorded["work_conserving"] = view ? "on" : "off";
  return std::make_unique<QuadraticPolicy>(m, std::move(h), "quadratic", std::move(recorded),
                                           std::move(view), given_outside(m, p), greedy_method(p));
}

std::unique_ptr<Policy> make_search(const std::string& name, const Model& m, const Params& p,
                                    const PolicyContext& context) {
  if (p.has("load")) return make_loaded(name, "load", m, p);
  PolicySearchConfig c = search_config(p);
  c.stop = context.stop;
  c.progress = context.progress;
  const QuadraticValue start = given_or_default(m, p);
  auto view = work_conserving_view(m, p);
  const auto began = std::chrono::steady_clock::now();
  PolicySearchResult r = search_quadratic(m, start, c, view);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
  ParamMap recorded = p.texts();
  recorded["coefficients"] = format_double_list(start.coefficients());
  recorded["work_conserving"] = view ? "on" : "off";
  recorded["trained_coefficients"] = format_double_list(r.value.coefficients());
  recorded["train_start_reward"] = format_double(r.start_reward);
  recorded["train_final_reward"] = format_double(r.final_reward);
  recorded["train_evaluations"] = std::to_string(r.evaluations);
  recorded["train_seconds"] = fmt::format("{:.3f}", seconds);
  recorded["train_refits"] = std::to_string(r.refits);
  recorded["train_round_best"] = format_double_list(r.round_best);
  recorded["train_round_median"] = format_double_list(r.round_median);
  recorded["train_round_spread"] = format_double_list(r.round_spread);
  recorded["train_finalist_rewards"] = format_double_list(r.finalist_rewards);
  if (c.validation_reruns > 0) {
    recorded["train_start_mean"] = format_double(r.start_mean);
    recorded["train_finalist_means"] = format_double_list(r.finalist_means);
  }
  if (r.outside) {
    recorded["outside"] = format_double_list(r.outside->h.coefficients());
    recorded["outside_level"] = format_double(r.outside->level);
  }
  return std::make_unique<QuadraticPolicy>(m, std::move(r.value), name, std::move(recorded),
                                           std::move(view), std::move(r.outside), c.method);
}

}  // namespace

void add_quadratic_policies(PolicyRegistry& r) {
  r.add({"quadratic",
         "greedy in a quadratic h of the state: argmin_a E[h(s') | s, a] over the exact "
         "transitions (h = sum q_k^2 / 2 is MaxWeight's drift to first order, a linear h an index "
         "rule)",
         ParamSchema{coefficients_param("quadratic"),
                     ParamDef("outside", ParamType::kDoubleList)
                         .derived()
                         .doc("quadratic: the coefficients of the h the policy is greedy in where "
                              "||s||_1 passes outside_level (policy-search records its start "
                              "there)"),
                     ParamDef("outside_level", ParamType::kDouble)
                         .derived()
                         .range(0, 1e300)
                         .doc("quadratic: the ||s||_1 beyond which the outside h acts"),
                     work_conserving_param(), greedy_param(),
                     ParamDef("file", ParamType::kString)
                         .derived()
                         .doc("quadratic: a policy file written by --save-policy (its h, outside "
                              "h, work conservation and greedy method; refused for another "
                              "model)")},
         "", needs_transitions,
         [](const Model& m, const Params& p, const PolicyContext& c) {
           return check_quadratic(m, p, c, false);
         },
         make_quadratic});
  // The two names share their parameters; each has its own defaults.
  auto search_params = [](const PolicySearchConfig& d) {
    return ParamSchema{
        coefficients_param("policy-search: the start of the search"),
        work_conserving_param(),
        greedy_param(),
        ParamDef("load", ParamType::kString)
            .derived()
            .doc("policy-search: run the policy a --save-policy file holds instead of training "
                 "(refused for another model)"),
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
            .range(10, 1e10)
            .doc("policy-search: steps each candidate is simulated for (after a warm-up of a "
                 "tenth); the validation runs take validation_steps, or 4 times these when "
                 "it is 0"),
        ParamDef("train_seed", ParamType::kUInt)
            .def(std::to_string(d.seed))
            .doc("policy-search: the streams of the search"),
        ParamDef("shadow", ParamType::kBool)
            .def(d.shadow)
            .doc("policy-search: score candidates (and the validation runs, so the train_*_reward "
                 "figures) by their average cost with shadow functions as control variates "
                 "(monomials of the state up to degree 3, 2 from 7 coordinates, squares from 13); "
                 "the paired differences of candidates were 13 and 38 times less noisy on "
                 "dg_reentrant_6 and criss_cross_ih; false: the plain average"),
        ParamDef("fallback", ParamType::kBool)
            .def(d.fallback)
            .doc("policy-search: act by the start's h where ||s||_1 passes the largest level of "
                 "the start's validation run (recorded as outside and outside_level), so the "
                 "trained policy is stable wherever the start is"),
        ParamDef("fallback_scale", ParamType::kDouble)
            .def(d.fallback_scale)
            .open_range(0, 1e6)
            .doc("policy-search: the fallback's level as a multiple of the start's validation "
                 "peak"),
        ParamDef("spread", ParamType::kDouble)
            .def(d.spread)
            .open_range(0, 100)
            .doc("policy-search: the initial standard deviation of each coefficient, relative "
                 "to the start's scale"),
        ParamDef("restarts", ParamType::kInt)
            .def(d.restarts)
            .range(1, PolicySearchConfig::kMaxRestarts)
            .doc("policy-search: independent searches (search k on the streams of train_seed + "
                 "k), the best of all their finalists on the one validation stream kept"),
        ParamDef("validation_steps", ParamType::kUInt)
            .def(std::to_string(d.validation_steps))
            .range(0, 1e10)
            .doc("policy-search: steps of each validation run, after a warm-up of a tenth (0: 4 x "
                 "train_steps)"),
        ParamDef("validation_reruns", ParamType::kInt)
            .def(d.validation_reruns)
            .range(0, PolicySearchConfig::kMaxValidationReruns)
            .doc("policy-search: validation runs more of the start and of every finalist, on "
                 "streams 1..R that all of them share; the best mean over the runs is kept")};
  };
  const PolicySearchConfig recommended = planner_config();
  for (const std::string name : {"policy-search", "planner"}) {
    r.add({name,
           name == "planner"
               ? fmt::format("the recommended policy for queueing networks: policy-search "
                             "with {} candidates per round, {} restarts and {}-step validation "
                             "runs (a quadratic h trained before the run by the cross-entropy "
                             "method, then greedy in it, work-conserving on networks); every "
                             "parameter can be set",
                             recommended.population, recommended.restarts,
                             recommended.validation_steps)
               : "the quadratic policy whose coefficients a cross-entropy search finds by "
                 "simulating candidates on common streams before the run (never worse than its "
                 "start on the search's validation stream)",
           search_params(name == "planner" ? recommended : PolicySearchConfig{}), "",
           needs_transitions,
           [](const Model& m, const Params& p, const PolicyContext& c) {
             return check_quadratic(m, p, c, true);
           },
           [name](const Model& m, const Params& p, const PolicyContext& c) {
             return make_search(name, m, p, c);
           }});
  }
}

}  // namespace stablerl::detail
