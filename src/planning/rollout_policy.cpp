#include "stablerl/planning/rollout_policy.hpp"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "arena_slot.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/planning/planner_policy.hpp"

namespace stablerl {

RolloutPolicy::RolloutPolicy(const Model& model, std::unique_ptr<Policy> base, RolloutConfig config,
                             std::shared_ptr<const WorkConservingModel> view)
    : model_(model),
      view_(std::move(view)),
      plan_model_(view_ ? static_cast<const Model&>(*view_) : model),
      config_(config),
      leaf_(plan_model_, std::move(base), config.steps, 1, config.gamma) {
  if (!model.deterministic_reward()) {
    throw Error("policy", "rollout", "a model whose reward R(s, a) is deterministic");
  }
}

ParamMap RolloutPolicy::params() const {
  ParamMap m = leaf_.params();
  m.erase("leaf");
  m.erase("rollout_count");
  m["C"] = std::to_string(config_.width);
  m["gamma"] = format_double(config_.gamma);
  m["margin"] = format_double(config_.margin);
  m["crn"] = config_.crn ? "true" : "false";
  m["work_conserving"] = view_ ? "on" : "off";
  return m;
}

Decision RolloutPolicy::decide(State s, Rng& plan_rng, Rng& action_rng) {
  const std::size_t actions = model_.num_actions(), c = static_cast<std::size_t>(config_.width);
  // The base policy's own choice, as the view would carry it out.
  std::size_t base = leaf_.base().decide(s, action_rng, action_rng).action;
  if (view_) base = view_->effective(s, base);
  distinct_.clear();
  for (std::size_t a = 0; a < actions; ++a) {
    const std::size_t e = view_ ? view_->effective(s, a) : a;
    if (std::find(distinct_.begin(), distinct_.end(), e) == distinct_.end()) distinct_.push_back(e);
  }
  Decision d;
  if (distinct_.size() == 1) {
    d.action = distinct_[0];
    return d;
  }
  const std::uint64_t key = plan_rng.next_u64();
  values_.assign(distinct_.size() * c, 0.0);
  // Rollout (j, i) depends only on its stream, keyed by (key, i), so the rollouts run as
  // parallel tasks (both cores inside one decision) with the same result for any thread count;
  // each worker thread has its own copy of the base policy and buffers.
  const std::size_t workers = detail::arena_slots();
  while (workers_.size() < workers) {
    workers_.push_back(std::make_unique<Worker>(
        Worker{RolloutLeaf(plan_model_, leaf_.base().clone(), config_.steps, 1, config_.gamma),
               std::vector<double>(model_.dim())}));
  }
  const std::size_t tasks = distinct_.size() * c;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks, 1),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      Worker& w = *workers_[detail::arena_slot(workers_.size())];
                      for (std::size_t t = range.begin(); t < range.end(); ++t) {
                        const std::size_t j = t / c, i = t % c;
                        // Common random numbers: draw i of every action on the same stream.
                        Rng stream(key, config_.crn ? i + 1 : t + 1, 0, Task::kPlanning);
                        double reward = 0;
                        plan_model_.sample(s, distinct_[j], 1, stream, w.next,
                                           std::span<double>(&reward, 1));
                        values_[t] = reward + config_.gamma * w.leaf.value(w.next, stream);
                      }
                    });
  d.samples = static_cast<std::uint64_t>(distinct_.size() * c) *
              static_cast<std::uint64_t>(config_.steps + 1);
  auto mean = [&](std::size_t j) {
    double sum = 0;
    for (std::size_t i = 0; i < c; ++i) sum += values_[j * c + i];
    return sum / static_cast<double>(c);
  };
  std::size_t best = 0, base_j = 0;
  for (std::size_t j = 0; j < distinct_.size(); ++j) {
    if (mean(j) > mean(best)) best = j;
    if (distinct_[j] == base) base_j = j;
  }
  ++decisions_;
  d.action = distinct_[best];
  if (best != base_j && config_.margin > 0 && c >= 2) {
    double sum = 0, sum_sq = 0;
    for (std::size_t i = 0; i < c; ++i) {
      const double diff = values_[best * c + i] - values_[base_j * c + i];
      sum += diff;
      sum_sq += diff * diff;
    }
    const double n = static_cast<double>(c), m = sum / n;
    const double se = std::sqrt(std::max(0.0, (sum_sq - n * m * m) / (n - 1)) / n);
    if (!(m > config_.margin * se)) {
      d.action = base;
      ++kept_base_;
    } else {
      ++switched_;
    }
  }
  return d;
}

std::unique_ptr<Policy> RolloutPolicy::clone() const {
  auto copy = std::make_unique<RolloutPolicy>(model_, leaf_.base().clone(), config_, view_);
  copy->set_name(name_);
  return copy;
}

double RolloutPolicy::expected_samples_per_decision() const {
  return static_cast<double>(model_.num_actions()) * static_cast<double>(config_.width) *
         static_cast<double>(config_.steps + 1);
}

PolicyReport RolloutPolicy::report() const {
  PolicyReport r = lookahead_report(model_, config_.gamma, static_cast<double>(config_.steps + 1));
  const auto fraction = [this](std::uint64_t n) {
    return decisions_ ? static_cast<double>(n) / static_cast<double>(decisions_) : 0.0;
  };
  r.figures.emplace_back("kept_base_fraction", fraction(kept_base_));
  r.figures.emplace_back("switched_fraction", fraction(switched_));
  return r;
}

}  // namespace stablerl
