// `stablerl network show NAME|FILE` and `stablerl solve NAME --cap M [--average]`.

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <iostream>

#include "cli_common.hpp"
#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl::cli {
namespace {

struct ShowArgs {
  std::string network;
};

int show(const ShowArgs& a) {
  NetworkSpec spec = load_network(a.network);
  TrafficReport t = traffic_equations(spec);
  Network model(spec, spec.name, {});
  std::cout << fmt::format("network  {} ({} time){}\n", spec.name,
                           spec.time == TimeModel::kSlotted ? "slotted" : "uniformized",
                           spec.description.empty() ? "" : ": " + spec.description);
  std::cout << fmt::format("classes  {}, servers {}, actions {}\n", spec.num_classes(),
                           spec.num_servers(), model.num_actions());
  std::cout << "class    lambda    effective arrival a_k (a = lambda + R^T a)   next\n";
  for (std::size_t k = 0; k < spec.num_classes(); ++k) {
    std::string next;
    for (std::size_t j = 0; j < spec.num_classes(); ++j) {
      if (spec.classes[k].route[j] > 0) {
        next += fmt::format("{}{} ({:g})", next.empty() ? "" : ", ", spec.classes[j].name,
                            spec.classes[k].route[j]);
      }
    }
    std::cout << fmt::format("{:<8} {:<9g} {:<44.6g} {}\n", spec.classes[k].name,
                             spec.classes[k].lambda, t.arrival[k], next.empty() ? "exit" : next);
  }
  std::cout << "server   load (sum of a_k / mu[s][k] over its dedicated classes)\n";
  for (std::size_t s = 0; s < spec.num_servers(); ++s) {
    std::string classes;
    for (int k : model.servable(s)) classes += (classes.empty() ? "" : ", ") + spec.classes[k].name;
    std::cout << fmt::format("{:<8} {:.6g} {} (serves {})\n", spec.servers[s].name, t.load[s],
                             t.load[s] < 1 ? "< 1" : ">= 1: overloaded", classes);
  }
  if (!t.flexible.empty()) {
    std::string f;
    for (std::size_t k : t.flexible) f += (f.empty() ? "" : ", ") + spec.classes[k].name;
    std::cout << "flexible classes (served by several servers, work shared, not in the loads): "
              << f << "\n";
  }
  for (const auto& g : spec.exclusive) {
    std::string names;
    double load = 0;
    for (std::size_t k : g) {
      names += (names.empty() ? "" : ", ") + spec.classes[k].name;
      double best = 0;
      for (const auto& sv : spec.servers) best = std::max(best, sv.mu[k]);
      load += t.arrival[k] / best;
    }
    std::cout << fmt::format(
        "exclusive group {{{}}}: at most one served per step; load at least "
        "{:.6g}\n",
        names, load);
  }
  std::cout << "\n# the spec back as TOML\n" << spec.to_toml();
  return 0;
}

struct SolveArgs {
  std::string model;
  std::vector<std::string> set;
  std::string cap = "20", gamma = "0.9", out, memory, tolerance = "1e-6", check_cap;
  std::string lost_jobs = "block", simulate = "0";
  bool average = false;
};

// Condition 2 made visible: the discounted optimum of the box, acting at the nearest box state
// with nothing added, simulated on the untruncated model. Mass piling at the cap is the tell
// that it is not stable, whatever a planner that approximates it does.
void report_simulation(const Model& model, const ValueIterationSolution& sol, std::uint64_t steps,
                       bool charged) {
  SimulationConfig c;
  c.steps = steps;
  c.reps = 4;
  c.every = 1;
  c.levels = {};
  check_memory("--simulate", simulation_bytes(c, model.dim(), 0), default_memory_limit(),
               "the simulation of the discounted optimum");
  const ValueIterationPolicy policy(std::make_shared<const ValueIterationSolution>(sol));
  const SimulationResult r = simulate(model, policy, c);
  const double cap = static_cast<double>(sol.cap);
  double at_cap = 0, total = 0;
  std::vector<std::span<const double>> norms, lyapunov;
  for (const ReplicationResult& rep : r.reps) {
    for (std::size_t t = 0; t * r.dim < rep.states.size(); ++t) {
      bool full = false;
      for (std::size_t k = 0; k < r.dim; ++k) full |= rep.states[t * r.dim + k] >= cap;
      at_cap += full;
      ++total;
    }
    norms.emplace_back(rep.norms);
    lyapunov.emplace_back(rep.lyapunov);
  }
  const StabilityReport d = diagnose(norms, lyapunov);
  std::cout << fmt::format(
      "discounted optimum simulated untruncated ({} steps x 4, nearest box state outside): "
      "{:.3g}% of steps with a buffer at or past the cap; {}: {}\n",
      steps, 100 * at_cap / std::max(total, 1.0), d.verdict, d.reason);
  if (d.verdict == "unstable" || at_cap > 0.01 * total) {
    std::cout << fmt::format(
        "  this box's optimum piles jobs at its cap: {}at this gamma the discounted optimum "
        "need not be stable (the paper's Condition 2), and a planner that approximates it need "
        "not be either\n",
        charged ? ""
                : "with --lost-jobs block the truncation rewards turning jobs away (try "
                  "--lost-jobs charge); if it persists, ");
  }
}

int solve(const SolveArgs& a) {
  ParamMap overrides;
  add_set_options(a.set, overrides);
  std::int64_t cap = parse_int("--cap", a.cap);
  if (cap < 1) throw Error("--cap", a.cap, "an integer >= 1");
  ComponentSpec spec = parse_component_spec(a.model, "model");
  for (const auto& [k, v] : overrides) spec.params[k] = v;
  auto model = builtin_models().create(spec);
  auto box = truncate(*model, cap);
  const double limit =
      a.memory.empty() ? default_memory_limit() : parse_double("--memory", a.memory);
  check_memory("--memory", box_memory_bound(*box, cap), limit,
               fmt::format("the value-iteration tables of {} at cap {}", a.model, cap));
  ValueIterationSolution sol;
  const std::vector<double> init = box->initial_state();
  const LostJobs lost_jobs = a.lost_jobs == "charge" ? LostJobs::kCharge : LostJobs::kBlock;
  if (a.lost_jobs != "block" && a.lost_jobs != "charge") {
    throw Error("--lost-jobs", a.lost_jobs, "block or charge");
  }
  if (a.average) {
    AverageConfig config;
    config.cap = cap;
    config.lost_jobs = lost_jobs;
    config.tolerance = parse_double("--tolerance", a.tolerance);
    // Below 1e-12 the certified interval's width is the rounding of doubles: no number of
    // sweeps reaches it (1e-16 ran 1e7 sweeps and then suggested a multichain box).
    require_in("--tolerance", config.tolerance, 1e-12, 1.0, false, false);
    // Smaller caps to solve first, ascending, each warm-starting the next: the last one is
    // the cap-convergence check.
    std::vector<std::int64_t> checks = a.check_cap.empty()
                                           ? std::vector<std::int64_t>{cap / 2}
                                           : parse_int_list("--check-cap", a.check_cap);
    if (checks == std::vector<std::int64_t>{0}) checks.clear();
    for (std::size_t i = 0; i < checks.size(); ++i) {
      if (checks[i] < 1 || checks[i] >= cap || (i > 0 && checks[i] <= checks[i - 1])) {
        throw Error("--check-cap", a.check_cap,
                    fmt::format("0 (no check) or ascending caps from 1 to below --cap {}", cap));
      }
    }
    const std::int64_t check_cap = checks.empty() ? 0 : checks.back();
    const bool linear = !model->reward_bounds().bounded();
    auto report = [&](const ValueIterationSolution& s, double seconds) {
      std::cout << fmt::format(
          "cap {:<5} optimal average reward per step in [{:.10g}, {:.10g}] (certified), {} "
          "sweeps, {:.3g} s\n",
          s.cap, s.gain_lower, s.gain_upper, s.iterations, seconds);
    };
    auto timed = [&](std::int64_t c, const ValueIterationSolution* warm) {
      const auto t0 = std::chrono::steady_clock::now();
      AverageConfig cc = config;
      cc.cap = c;
      cc.warm_start = warm;
      ValueIterationSolution s = solve_average(c == cap ? *box : *truncate(*model, c), cc);
      report(s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      return s;
    };
    ValueIterationSolution small;
    for (std::int64_t c : checks) small = timed(c, small.v.empty() ? nullptr : &small);
    sol = timed(cap, check_cap > 0 ? &small : nullptr);
    std::cout << fmt::format("average reward per step (optimal, cap {}): {:.8g}\n", cap, sol.gain);
    if (linear) {
      std::cout << fmt::format(
          "average holding cost (= average number of jobs when c = 1): {:.8g} in [{:.8g}, "
          "{:.8g}]\n",
          -sol.gain, -sol.gain_upper, -sol.gain_lower);
    }
    if (check_cap > 0) {
      const double change = sol.gain - small.gain;
      std::cout << fmt::format(
          "cap convergence: from cap {} to cap {} the gain changed by {:+.3g} ({:+.3g}%); {}\n",
          check_cap, cap, change, 100 * change / std::max(std::fabs(sol.gain), 1e-300),
          std::fabs(change) <= 1e-3 * std::max(1.0, std::fabs(sol.gain))
              ? "the cap is large enough at 0.1%"
              : "the cap still matters: raise --cap until the change is small");
    }
  } else {
    double gamma = parse_double("--gamma", a.gamma);
    const std::int64_t sim_steps = parse_int("--simulate", a.simulate);
    if (sim_steps < 0) throw Error("--simulate", a.simulate, "an integer >= 0 (0: skip)");
    ValueIterationConfig config{gamma, cap};
    config.lost_jobs = lost_jobs;
    sol = solve_discounted(*box, config);
    std::cout << fmt::format(
        "optimal discounted value V*(s_0) at s_0 = ({}), gamma {}, cap {}: "
        "{:.8g} (error bound {:.2g})\n",
        format_double_list(init), gamma, cap, sol.value(init), sol.error_bound);
    if (sim_steps > 0) {
      report_simulation(*model, sol, static_cast<std::uint64_t>(sim_steps),
                        lost_jobs == LostJobs::kCharge);
    }
  }
  std::cout << fmt::format("optimal action at s_0: {} ({} iterations)\n",
                           box->action_name(sol.policy[sol.index(init)]), sol.iterations);
  if (!a.out.empty()) {
    write_file_atomic(a.out, [&](std::ostream& out) {
      for (std::size_t i = 0; i < box->dim(); ++i) out << "q" << i + 1 << ",";
      out << "action,action_name," << (a.average ? "bias" : "value") << "\n";
      std::vector<double> x(box->dim());
      const std::size_t side = static_cast<std::size_t>(cap) + 1;
      for (std::size_t idx = 0; idx < sol.num_states(); ++idx) {
        std::size_t rest = idx;
        for (std::size_t i = box->dim(); i-- > 0;) {
          x[i] = static_cast<double>(rest % side);
          rest /= side;
        }
        for (double v : x) out << v << ",";
        out << sol.policy[idx] << ",\"" << box->action_name(sol.policy[idx]) << "\","
            << format_double(sol.v[idx]) << "\n";
      }
    });
    std::cout << "wrote    " << a.out << " (the policy table)\n";
  }
  return 0;
}

}  // namespace

Runner add_network_command(CLI::App& app) {
  auto args = std::make_shared<ShowArgs>();
  CLI::App* cmd = app.add_subcommand("network", "inspect queueing networks");
  cmd->require_subcommand(1);
  CLI::App* sh = cmd->add_subcommand("show", "classes, servers, traffic equations, loads, TOML");
  sh->add_option("network", args->network, "a built-in network name or a TOML file")->required();
  return [args] { return show(*args); };
}

Runner add_solve_command(CLI::App& app) {
  auto args = std::make_shared<SolveArgs>();
  CLI::App* cmd = app.add_subcommand("solve", "exact optimum of a model truncated at --cap");
  cmd->add_option("model", args->model, "a model name (two_queue, lu_kumar, criss_cross_bh, ...)")
      ->required();
  cmd->add_option("--set", args->set, "model parameter key=value (repeatable)");
  cmd->add_option("--cap", args->cap, "every buffer capped at M")->capture_default_str();
  cmd->add_option("--gamma", args->gamma, "discount (discounted objective)")->capture_default_str();
  cmd->add_flag("--average", args->average, "average reward (relative value iteration)");
  cmd->add_option("--tolerance", args->tolerance,
                  "average: stop when the certified interval of the gain is narrower than this "
                  "times |gain|")
      ->capture_default_str();
  cmd->add_option("--check-cap", args->check_cap,
                  "average: also solve at this smaller cap (default --cap / 2, 0 for none), "
                  "report the change, and start the large solve from it; a list of ascending "
                  "caps solves each in turn, warm-starting the next");
  cmd->add_option("--lost-jobs", args->lost_jobs,
                  "block: arrivals to a full buffer are lost at no cost (the published optima's "
                  "truncation); charge: each costs its least holding cost in the untruncated "
                  "system (linear rewards)")
      ->capture_default_str();
  cmd->add_option("--simulate", args->simulate,
                  "discounted: simulate the box's optimum on the untruncated model for this many "
                  "steps x 4 and report its verdict and the time at the cap (0: skip)")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "write the policy table as CSV to this file");
  cmd->add_option("--memory", args->memory,
                  "bytes the solver may hold, checked before it starts (default half the "
                  "physical memory)");
  return [args] { return solve(*args); };
}

}  // namespace stablerl::cli
