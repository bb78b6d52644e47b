#include "stablerl/eval/aggregate.hpp"

#include <algorithm>
#include <cmath>

namespace stablerl {

MeanSe mean_se(const std::vector<double>& xs) {
  MeanSe m;
  if (xs.empty()) return m;
  const double n = static_cast<double>(xs.size());
  for (double x : xs) m.mean += x;
  m.mean /= n;
  if (xs.size() > 1) {
    double ss = 0;
    for (double x : xs) ss += (x - m.mean) * (x - m.mean);
    m.se = std::sqrt(ss / (n - 1) / n);
  }
  return m;
}

Aggregate aggregate(const SimulationResult& result) {
  Aggregate agg;
  std::vector<double> avg, fin, rew, controlled;
  double samples = 0, states = 0;
  const std::size_t levels = result.reps.empty() ? 0 : result.reps.front().frac_above.size();
  std::vector<std::vector<double>> frac(levels);
  std::vector<std::vector<double>> figures;
  for (const auto& r : result.reps) {
    if (r.steps_done == 0) continue;  // interrupted before it started: no figures to average
    ++agg.replications;
    avg.push_back(r.time_avg_l1);
    fin.push_back(r.final_l1);
    rew.push_back(r.mean_reward);
    if (!std::isnan(r.mean_reward_controlled)) controlled.push_back(r.mean_reward_controlled);
    agg.max_l1 = std::max(agg.max_l1, r.max_l1);
    for (std::size_t i = 0; i < levels; ++i) frac[i].push_back(r.frac_above[i]);
    samples += r.total_samples;
    states += r.total_states;
    agg.decisions += r.steps_done;
    const PolicyReport& pr = r.policy_report;
    if (pr.section.empty()) continue;
    if (agg.policy_section.empty()) {
      agg.policy_section = pr.section;
      for (const auto& f : pr.figures) agg.policy_figures.push_back({f.first, {}});
      figures.resize(pr.figures.size());
    }
    for (std::size_t i = 0; i < pr.figures.size() && i < figures.size(); ++i) {
      figures[i].push_back(pr.figures[i].second);
    }
  }
  agg.time_avg_l1 = mean_se(avg);
  agg.final_l1 = mean_se(fin);
  agg.mean_reward = mean_se(rew);
  if (!controlled.empty()) agg.mean_reward_controlled = mean_se(controlled);
  for (auto& f : frac) agg.frac_above.push_back(mean_se(f));
  for (std::size_t i = 0; i < figures.size(); ++i)
    agg.policy_figures[i].second = mean_se(figures[i]);
  if (agg.decisions) {
    agg.samples_per_decision = samples / static_cast<double>(agg.decisions);
    agg.states_per_decision = states / static_cast<double>(agg.decisions);
  }
  if (result.wall_seconds > 0) {
    agg.decisions_per_second = static_cast<double>(agg.decisions) / result.wall_seconds;
  }
  return agg;
}

}  // namespace stablerl
