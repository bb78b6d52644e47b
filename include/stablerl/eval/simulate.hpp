#pragma once
// The simulation loop: T steps of the real system from s_0 under a policy, R replications in
// parallel (oneTBB). Replication r at step t draws its transition, its planning samples and its
// action choice from the streams keyed (seed, r, t, task), so results never depend on the
// number of threads or on scheduling.

#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// What to simulate and record.
struct SimulationConfig {
  std::uint64_t steps = 1000;  ///< T >= 1
  std::uint64_t reps = 4;      ///< R >= 1
  std::uint64_t seed = 1;
  int threads = 0;          ///< 0: one per core
  std::uint64_t every = 1;  ///< keep every N-th step in the trajectory (0: keep none)
  /// Steps at the start left out of the averages (mean reward, time-average ||s||_1, the level
  /// fractions): steady-state figures after a discarded warm-up. < steps.
  std::uint64_t warmup = 0;
  std::vector<double> levels{10, 20, 50};  ///< report the fraction of steps with ||q||_1 > b
  std::vector<double> initial_state;       ///< empty: the model's
  bool record_norms = true;  ///< keep ||s_t|| and L(s_t) of every step for diagnostics
  /// Also estimate the mean reward with shadow-function control variates
  /// (stablerl/core/shadow_average.hpp); needs a model with explicit transitions.
  bool control_variates = false;
  /// Throws stablerl::Error naming the first bad field.
  void validate(const Model& model) const;
};

/// Bytes a simulation keeps (the kept trajectory rows, `columns` extra values each, and 16
/// bytes per step for diagnostics), computed in doubles so that no product overflows.
double simulation_bytes(const SimulationConfig& config, std::size_t dim, std::size_t columns);

/// One replication: online summaries over all its steps and the kept trajectory rows.
struct ReplicationResult {
  std::uint64_t steps_done = 0;
  double time_avg_l1 = 0;  ///< (1/(T - W)) sum_{W<=t<T} ||s_t||_1, W the warm-up
  double max_l1 = 0;       ///< max_{t<T} ||s_t||_1
  double final_l1 = 0;     ///< ||s_T||_1
  double mean_reward = 0;  ///< (1/(T - W)) sum_{W<=t<T} R(s_t, a_t)
  /// The same average with control variates (NaN unless SimulationConfig::control_variates).
  double mean_reward_controlled = NAN;
  /// Steps at which the control variates' fit was read clipped (ShadowAverage::clipped_steps):
  /// where they are many, the controlled mean is closer to the plain one.
  std::uint64_t controlled_clipped_steps = 0;
  /// Steps read at their plain rewards because the fit that weighs them added noise
  /// (ShadowAverage::Reading::plain_steps).
  std::uint64_t controlled_plain_steps = 0;
  std::vector<double> frac_above;  ///< per level b: fraction of W <= t < T with ||s_t||_1 > b
  double total_samples = 0;        ///< generative-model samples over the run
  double total_states = 0;         ///< distinct states the planner evaluated, summed over steps
  double wall_seconds = 0;
  std::vector<double> final_state;  ///< s_T
  std::vector<double> norms;        ///< model norm ||s_t|| for every t < T (stability tests)
  std::vector<double> lyapunov;     ///< L(s_t) for every t < T (the norm where L is unknown)
  PolicyReport policy_report;       ///< what the policy said after the last step

  // Kept rows (t = 0, every, 2 every, ...): s_t, a_t, R(s_t, a_t), samples drawn at t.
  std::vector<std::uint64_t> t;
  std::vector<double> states;  ///< flat, dim per row
  std::vector<std::uint32_t> actions;
  std::vector<double> rewards;
  std::vector<std::uint64_t> samples;
  /// The policy's step columns (SimulationResult::step_columns), flat, one row per kept step.
  std::vector<double> columns;
};

/// All replications of a run.
struct SimulationResult {
  std::size_t dim = 0;
  std::vector<std::string> step_columns;  ///< Policy::step_columns() of the policy that ran
  std::vector<ReplicationResult> reps;
  double wall_seconds = 0;
  bool interrupted = false;  ///< a stop was requested; reps hold what was done before it
};

/// Runs the simulation. `stop`, when given, is polled every step (e.g. set by SIGINT);
/// `progress`, when given, is incremented once per completed step of any replication.
SimulationResult simulate(const Model& model, const Policy& policy, const SimulationConfig& config,
                          const std::atomic<bool>* stop = nullptr,
                          std::atomic<std::uint64_t>* progress = nullptr);

}  // namespace stablerl
