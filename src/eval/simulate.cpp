#include "stablerl/eval/simulate.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/interrupted.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/core/shadow_average.hpp"

namespace stablerl {

void SimulationConfig::validate(const Model& model) const {
  if (steps < 1) throw Error("steps", std::to_string(steps), "an integer >= 1");
  if (reps < 1) throw Error("reps", std::to_string(reps), "an integer >= 1");
  if (warmup >= steps) {
    throw Error("warmup", std::to_string(warmup),
                fmt::format("fewer steps than the run's {} (the averages need at least one step "
                            "after the warm-up)",
                            steps));
  }
  if (threads < 0) throw Error("threads", std::to_string(threads), "0 (all cores) or >= 1");
  for (double b : levels) require_in("levels", b, 0.0, INFINITY, false, true);
  if (control_variates) model.require_explicit_transitions("control_variates");
  if (threads > 1024) throw Error("threads", std::to_string(threads), "0 (all cores) to 1024");
  if (!initial_state.empty()) check_initial_state(model, initial_state, "init");
}

double simulation_bytes(const SimulationConfig& c, std::size_t dim, std::size_t columns) {
  const double steps = static_cast<double>(c.steps), reps = static_cast<double>(c.reps);
  const double kept = c.every ? std::floor((steps - 1) / static_cast<double>(c.every)) + 1 : 0;
  const double row =
      8 + 8 * static_cast<double>(dim) + 4 + 8 + 8 + 8 * static_cast<double>(columns);
  const double norms = c.record_norms ? 16 * steps : 0;
  return reps * (kept * row + norms + 8 * static_cast<double>(dim));
}

namespace {

using Clock = std::chrono::steady_clock;

ReplicationResult run_replication(const Model& model, const Policy& prototype,
                                  const SimulationConfig& cfg, std::uint64_t rep,
                                  const std::atomic<bool>* stop,
                                  std::atomic<std::uint64_t>* progress) {
  const std::size_t d = model.dim();
  std::unique_ptr<Policy> policy = prototype.clone();
  policy->set_stop_flag(stop);
  const std::size_t columns = std::min(prototype.step_columns().size(), Decision::kMaxColumns);
  ReplicationResult out;
  out.frac_above.assign(cfg.levels.size(), 0.0);
  std::vector<double> s = cfg.initial_state.empty() ? model.initial_state() : cfg.initial_state;
  std::vector<double> next(d);
  double reward = 0, sum_l1 = 0, sum_reward = 0;
  std::vector<std::uint64_t> above(cfg.levels.size(), 0);
  const std::size_t kept =
      cfg.every ? static_cast<std::size_t>((cfg.steps - 1) / cfg.every + 1) : 0;
  out.t.reserve(kept);
  out.states.reserve(kept * d);
  out.actions.reserve(kept);
  out.rewards.reserve(kept);
  out.samples.reserve(kept);
  out.columns.reserve(kept * columns);
  if (cfg.record_norms) {
    out.norms.reserve(cfg.steps);
    out.lyapunov.reserve(cfg.steps);
  }

  ShadowAverage controlled(d, cfg.control_variates ? cfg.steps - cfg.warmup : 0, true,
                           model.reward_bounds());
  Transitions next_law;
  auto start = Clock::now();
  std::uint64_t t = 0;
  for (; t < cfg.steps; ++t) {
    if (stop && stop->load(std::memory_order_relaxed)) break;
    Rng plan(cfg.seed, rep, t, Task::kPlanning);
    Rng act(cfg.seed, rep, t, Task::kAction);
    Rng env(cfg.seed, rep, t, Task::kEnvironment);
    Decision dec;
    try {
      dec = policy->decide(s, plan, act);
    } catch (const Interrupted&) {
      break;  // a stop arrived inside the decision: step t is not part of the result
    }
    model.sample(s, dec.action, 1, env, next, std::span<double>(&reward, 1));

    const double l1 = l1_norm(s);
    out.max_l1 = std::max(out.max_l1, l1);
    if (t >= cfg.warmup) {
      sum_l1 += l1;
      sum_reward += reward;
      for (std::size_t i = 0; i < cfg.levels.size(); ++i) above[i] += l1 > cfg.levels[i];
      if (cfg.control_variates) {
        // Read as untrusted input: ShadowAverage reads one next state per outcome.
        explicit_transitions(model, s, dec.action, next_law);
        controlled.add(s, reward, next_law);
      }
    }
    out.total_samples += static_cast<double>(dec.samples);
    out.total_states += static_cast<double>(dec.states);
    if (cfg.record_norms) {
      const double norm = model.norm(s);
      out.norms.push_back(norm);
      out.lyapunov.push_back(model.lyapunov(s).value_or(norm));
    }
    if (cfg.every && t % cfg.every == 0) {
      out.t.push_back(t);
      out.states.insert(out.states.end(), s.begin(), s.end());
      out.actions.push_back(static_cast<std::uint32_t>(dec.action));
      out.rewards.push_back(reward);
      out.samples.push_back(dec.samples);
      out.columns.insert(out.columns.end(), dec.columns.begin(),
                         dec.columns.begin() + static_cast<long>(columns));
    }
    s.swap(next);
    if (progress) progress->fetch_add(1, std::memory_order_relaxed);
  }
  out.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  out.steps_done = t;
  const double n = t > cfg.warmup ? static_cast<double>(t - cfg.warmup) : 1.0;
  out.time_avg_l1 = sum_l1 / n;
  out.mean_reward = sum_reward / n;
  if (cfg.control_variates) {
    const ShadowAverage::Reading reading = controlled.reading();  // one fit for both
    out.mean_reward_controlled = reading.value;
    out.controlled_clipped_steps = controlled.clipped_steps();
    out.controlled_plain_steps = reading.plain_steps;
  }
  for (std::size_t i = 0; i < above.size(); ++i)
    out.frac_above[i] = static_cast<double>(above[i]) / n;
  out.final_state = s;
  out.final_l1 = l1_norm(s);
  out.policy_report = policy->report();
  return out;
}

}  // namespace

SimulationResult simulate(const Model& model, const Policy& policy, const SimulationConfig& cfg,
                          const std::atomic<bool>* stop, std::atomic<std::uint64_t>* progress) {
  cfg.validate(model);
  // A run checks the stored rows against its own limit first; this is the backstop for direct
  // calls.
  check_memory("memory", simulation_bytes(cfg, model.dim(), Decision::kMaxColumns),
               default_memory_limit(), "the stored trajectory and diagnostics");
  SimulationResult result;
  result.dim = model.dim();
  result.step_columns = policy.step_columns();
  if (result.step_columns.size() > Decision::kMaxColumns)
    result.step_columns.resize(Decision::kMaxColumns);
  result.reps.resize(cfg.reps);
  const int threads = cfg.threads > 0 ? cfg.threads : tbb::info::default_concurrency();
  tbb::task_arena arena(threads);
  auto start = Clock::now();
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, cfg.reps, 1),
                      [&](const tbb::blocked_range<std::uint64_t>& range) {
                        for (std::uint64_t r = range.begin(); r != range.end(); ++r) {
                          result.reps[r] = run_replication(model, policy, cfg, r, stop, progress);
                        }
                      });
  });
  result.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (const auto& r : result.reps) result.interrupted |= r.steps_done < cfg.steps;
  return result;
}

}  // namespace stablerl
