#include "stablerl/eval/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ostream>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/theory.hpp"
#include "stablerl/core/version.hpp"

namespace stablerl {
namespace {

nlohmann::json to_json(const MeanSe& m) {
  return {{"mean", m.mean}, {"se", m.se}};
}

nlohmann::json to_json(const ParamMap& m) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : m) j[k] = v;
  return j;
}

nlohmann::json number_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json theory_json(const TheoryFigures& t) {
  nlohmann::json j;
  j["gamma"] = number_or_null(t.gamma);
  j["actions"] = t.actions;
  j["r_max"] = number_or_null(t.r_max);
  j["v_max"] = number_or_null(t.v_max);
  nlohmann::json practical;
  practical["policy"] = t.policy;
  practical["C"] = t.width ? nlohmann::json(*t.width) : nlohmann::json(nullptr);
  practical["H"] = t.depth ? nlohmann::json(*t.depth) : nlohmann::json(nullptr);
  practical["samples_per_decision"] = t.samples_per_decision;
  practical["log10_samples_per_decision"] =
      t.samples_per_decision > 0 ? std::log10(t.samples_per_decision) : 0.0;
  practical["memory_bytes_bound"] = t.memory_bytes;
  practical["memory_limit"] = t.memory_limit;
  j["practical"] = practical;
  if (t.lemma1) {
    const theory::Lemma1& l = *t.lemma1;
    j["lemma1"] = {
        {"delta", l.delta},
        {"H", l.horizon},
        {"C", std::ceil(l.width)},
        {"log10_samples", l.log10_samples},
        {"error_bound", number_or_null(l.error_bound)},
        {"source",
         "Lemma 1: H = ceil(log_gamma delta), C of eq. spare_oracle_C, (|A| C)^h summed"}};
  }
  return j;
}

nlohmann::json diagnostics_json(const StabilityReport& r) {
  nlohmann::json j;
  j["steps"] = r.steps;
  j["replications"] = r.replications;
  j["window"] = {{"from", r.window_from}, {"to", r.window_to}};
  nlohmann::json tails = nlohmann::json::array();
  for (const auto& t : r.tail) {
    tails.push_back({{"b", t.b}, {"p", t.p}, {"ci", {t.lo, t.hi}}, {"se", t.se}});
  }
  j["tail"] = tails;
  nlohmann::json returns = nlohmann::json::array();
  for (const auto& x : r.return_times) {
    returns.push_back({{"b", number_or_null(x.b)},
                       {"excursions", x.excursions},
                       {"never_returned", x.never_returned},
                       {"mean", number_or_null(x.mean)},
                       {"median", number_or_null(x.median)},
                       {"q90", number_or_null(x.q90)},
                       {"q99", number_or_null(x.q99)},
                       {"max", number_or_null(x.max)}});
  }
  j["return_times"] = returns;
  nlohmann::json drift = nlohmann::json::array();
  for (const auto& b : r.drift) {
    drift.push_back({{"from", b.from},
                     {"to", b.to},
                     {"mean_level", b.mean_level},
                     {"count", b.count},
                     {"drift", b.drift},
                     {"se", number_or_null(b.se)}});
  }
  j["drift"] = drift;
  const Growth& g = r.growth;
  j["growth"] = {{"slope", g.slope},
                 {"slope_ci", {g.slope_lo, g.slope_hi}},
                 {"mean_level", g.mean_level},
                 {"rise_over_window", g.rise_over_window},
                 {"rise_threshold", g.rise_threshold},
                 {"step_scale", g.step_scale},
                 {"window", {{"from", g.from}, {"to", g.to}}},
                 {"method", g.method},
                 {"unit", "||s|| (the model's norm, Euclidean by default) per step"}};
  j["envelope"] = {{"max_norm_over_log2t", r.envelope.max_norm_over_log2t},
                   {"at_t", r.envelope.at_t}};
  j["verdict"] = r.verdict;
  j["reason"] = r.reason;
  return j;
}

std::optional<StabilityReport> diagnose_result(const SimulationResult& result,
                                               const StabilityOptions& options) {
  std::vector<std::span<const double>> norms, lyap;
  for (const auto& r : result.reps) {
    if (r.steps_done == 0) continue;
    if (r.norms.size() < 4) return std::nullopt;
    norms.emplace_back(r.norms);
    lyap.emplace_back(r.lyapunov);
  }
  if (norms.empty()) return std::nullopt;
  return diagnose(norms, lyap, options);
}

nlohmann::json summary_json(const RunResult& run) {
  const SimulationConfig& cfg = run.spec.simulation;
  const SimulationResult& result = run.simulation;
  const Aggregate& agg = run.aggregate;
  nlohmann::json j;
  j["version"] = version();
  j["command"] = run.spec.command;
  j["seed"] = cfg.seed;
  j["model"] = {{"name", run.model->name()}, {"params", to_json(run.model->params())}};
  std::vector<std::string> actions;
  for (std::size_t a = 0; a < run.model->num_actions(); ++a) {
    actions.push_back(run.model->action_name(a));
  }
  j["model"]["actions"] = actions;
  j["policy"] = {{"name", run.policy->name()}, {"params", to_json(run.policy->params())}};
  j["simulation"] = {{"steps", cfg.steps},
                     {"reps", cfg.reps},
                     {"every", cfg.every},
                     {"warmup", cfg.warmup},
                     {"levels", cfg.levels},
                     {"control_variates", cfg.control_variates},
                     {"initial_state",
                      cfg.initial_state.empty() ? run.model->initial_state() : cfg.initial_state}};
  j["theory"] = theory_json(run.theory);
  j["interrupted"] = result.interrupted;
  nlohmann::json res;
  res["replications"] = agg.replications;
  res["time_avg_l1"] = to_json(agg.time_avg_l1);
  res["final_l1"] = to_json(agg.final_l1);
  res["mean_reward"] = to_json(agg.mean_reward);
  if (cfg.control_variates) res["mean_reward_controlled"] = to_json(agg.mean_reward_controlled);
  res["max_l1"] = agg.max_l1;
  nlohmann::json above = nlohmann::json::array();
  for (std::size_t i = 0; i < agg.frac_above.size(); ++i) {
    above.push_back({{"level", cfg.levels[i]}, {"fraction", to_json(agg.frac_above[i])}});
  }
  res["frac_above"] = above;
  res["decisions"] = agg.decisions;
  res["samples_per_decision"] = agg.samples_per_decision;
  res["states_per_decision"] = agg.states_per_decision;
  res["decisions_per_second"] = agg.decisions_per_second;
  res["wall_seconds"] = result.wall_seconds;
  res["build_seconds"] = run.build_seconds;  // the policy's training, before the simulation
  if (run.stability) {
    res["verdict"] = run.stability->verdict;
    res["verdict_reason"] = run.stability->reason;
  }
  j["results"] = res;
  if (!agg.policy_section.empty()) {
    nlohmann::json section;
    for (const auto& [name, m] : agg.policy_figures) section[name] = to_json(m);
    j[agg.policy_section] = section;
  }
  nlohmann::json reps = nlohmann::json::array();
  for (const auto& r : result.reps) {
    reps.push_back(
        {{"steps_done", r.steps_done},
         {"time_avg_l1", r.time_avg_l1},
         {"max_l1", r.max_l1},
         {"final_l1", r.final_l1},
         {"final_state", r.final_state},
         {"mean_reward", r.mean_reward},
         {"frac_above", r.frac_above},
         {"samples_per_decision",
          r.steps_done ? r.total_samples / static_cast<double>(r.steps_done) : 0.0},
         {"decisions_per_second",
          r.wall_seconds > 0 ? static_cast<double>(r.steps_done) / r.wall_seconds : 0.0}});
    auto& last = reps.back();
    if (cfg.control_variates) {
      last["mean_reward_controlled"] = number_or_null(r.mean_reward_controlled);
      last["controlled_clipped_steps"] = r.controlled_clipped_steps;
      last["controlled_plain_steps"] = r.controlled_plain_steps;
    }
    for (const auto& [name, x] : r.policy_report.figures) last[name] = number_or_null(x);
    for (const auto& [name, steps] : r.policy_report.events) {
      // The first 200 event times (for the adaptive planner delta is below 1e-60 by then).
      const std::size_t shown = std::min<std::size_t>(200, steps.size());
      last[name] =
          std::vector<std::uint64_t>(steps.begin(), steps.begin() + static_cast<long>(shown));
    }
  }
  j["replications"] = reps;
  return j;
}

void write_trajectory_csv(const std::filesystem::path& path, const Model& model,
                          const SimulationResult& result) {
  const std::size_t d = model.dim(), extra = result.step_columns.size();
  write_file_atomic(path, [&](std::ostream& out) {
    out << "rep,t";
    for (std::size_t i = 0; i < d; ++i) out << ",q" << i + 1;
    out << ",action,reward,samples";
    for (const auto& c : result.step_columns) out << "," << c;
    out << "\n";
    fmt::memory_buffer buf;
    for (std::size_t r = 0; r < result.reps.size(); ++r) {
      const auto& rep = result.reps[r];
      for (std::size_t row = 0; row < rep.t.size(); ++row) {
        buf.clear();
        fmt::format_to(std::back_inserter(buf), "{},{}", r, rep.t[row]);
        for (std::size_t i = 0; i < d; ++i) {
          fmt::format_to(std::back_inserter(buf), ",{}", rep.states[row * d + i]);
        }
        fmt::format_to(std::back_inserter(buf), ",{},{},{}", rep.actions[row], rep.rewards[row],
                       rep.samples[row]);
        for (std::size_t c = 0; c < extra; ++c) {
          fmt::format_to(std::back_inserter(buf), ",{}", rep.columns[row * extra + c]);
        }
        buf.push_back('\n');
        out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      }
    }
  });
}

std::string human_summary(const RunResult& run) {
  const SimulationConfig& cfg = run.spec.simulation;
  const Aggregate& agg = run.aggregate;
  std::string s;
  s += fmt::format("model    {} ({} actions)\n", run.model->name(), run.model->num_actions());
  s += fmt::format("policy   {}\n", run.policy->name());
  // A policy trained before the run (policy-search) says what its search found.
  const ParamMap pp = run.policy->params();
  if (pp.count("train_final_reward") && pp.count("train_start_reward")) {
    s += fmt::format(
        "trained  validation reward per step {} at the start -> {} ({} runs simulated)\n",
        pp.at("train_start_reward"), pp.at("train_final_reward"),
        pp.count("train_evaluations") ? pp.at("train_evaluations") : "?");
  }
  s += fmt::format("run      {} steps x {} replications, seed {}{}\n", cfg.steps, cfg.reps,
                   cfg.seed, run.simulation.interrupted ? "  [INTERRUPTED: partial results]" : "");
  s += fmt::format("||q||_1  time-average {:.4g} +- {:.2g} (se), final {:.4g}, max {:.4g}\n",
                   agg.time_avg_l1.mean, agg.time_avg_l1.se, agg.final_l1.mean, agg.max_l1);
  for (std::size_t i = 0; i < agg.frac_above.size(); ++i) {
    s +=
        fmt::format("         P(||q||_1 > {:g}) = {:.4g}\n", cfg.levels[i], agg.frac_above[i].mean);
  }
  s += fmt::format("reward   mean per step {:.5g} +- {:.2g} (se)\n", agg.mean_reward.mean,
                   agg.mean_reward.se);
  if (cfg.control_variates) {
    s += fmt::format("         with control variates {:.5g} +- {:.2g} (se)\n",
                     agg.mean_reward_controlled.mean, agg.mean_reward_controlled.se);
  }
  s += fmt::format("cost     {:.4g} samples per decision, {:.4g} decisions/s ({:.3g} s wall)\n",
                   agg.samples_per_decision, agg.decisions_per_second, run.simulation.wall_seconds);
  if (agg.states_per_decision > 0) {
    s += fmt::format("         {:.4g} distinct states evaluated per decision\n",
                     agg.states_per_decision);
  }
  if (!agg.policy_section.empty()) {
    std::string figures;
    for (const auto& [name, m] : agg.policy_figures) {
      figures += fmt::format("{}{} {:.4g}", figures.empty() ? "" : ", ", name, m.mean);
    }
    s += fmt::format("{:<8} {} (means over replications)\n", agg.policy_section, figures);
  }
  if (run.stability) {
    s += fmt::format("verdict  {}: {}\n", run.stability->verdict, run.stability->reason);
  }
  if (run.theory.lemma1 && run.theory.width && run.theory.depth) {
    const theory::Lemma1& l = *run.theory.lemma1;
    s += fmt::format(
        "theory   delta {:g}: Lemma 1 wants H = {}, C = {:.4g}, 10^{:.1f} samples "
        "per decision; this run uses C = {}, H = {}\n",
        l.delta, l.horizon, std::ceil(l.width), l.log10_samples, *run.theory.width,
        *run.theory.depth);
  }
  return s;
}

}  // namespace stablerl
