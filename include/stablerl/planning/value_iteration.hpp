#pragma once
// Discounted value iteration on a truncated integer box {0..M}^d, written once against the
// models' explicit transition distributions (Model::transitions). The model passed in must
// already be truncated (Model::truncated(M)), so that every next state stays in the box; the
// solution is the exact optimum of that finite MDP and, away from the cap, ground truth for the
// unbounded one (the cap matters only after about M steps, discounted by gamma^M).

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// What a job turned away at the cap costs the truncated problem.
///   kBlock   nothing: the classic truncation, which the published optima use. Blocking then
///            saves holding cost, so near the cap the truncated optimum may idle to keep a
///            buffer full and turn arrivals away.
///   kCharge  a lump cost for each lost class-k job of c_k (M + 1) / p_k + sum_j V_kj c_j / p_j,
///            where p_k is the per-step probability that class k completes a job with every
///            server able to serving it, and V_kj the expected later visits of that job to
///            class j: the least holding cost it would incur in the untruncated system, waiting
///            behind the M jobs ahead of it and then served along its route at full speed.
///            Linear rewards only (the charge is a holding cost).
enum class LostJobs { kBlock, kCharge };

/// The per-class charges of LostJobs::kCharge for a truncated queueing model at cap M; throws
/// stablerl::Error when the model has no queueing structure or a bounded reward.
std::vector<double> lost_job_charges(const Model& truncated_model, std::int64_t cap);

struct ValueIterationConfig {
  double gamma = 0.9;
  std::int64_t cap = 50;  ///< M: the box is {0..M}^d
  /// Stop when the sup-norm error bound falls below tolerance * max(1, max |V|): relative,
  /// because round-off in a sweep grows with |V| and an absolute target can sit below it.
  double tolerance = 1e-10;
  std::int64_t max_iterations = 1000000;
  /// 0: the infinite-horizon discounted problem. H >= 1: exactly H backups from V = 0, i.e.
  /// the H-step finite-horizon values that a depth-H oracle estimates.
  std::int64_t horizon = 0;
  /// Keep Q*(x, a) in the solution (only for boxes of at most kMaxStoredQValues pairs).
  bool store_q = true;
  LostJobs lost_jobs = LostJobs::kBlock;
};

/// Above this many (state, action) pairs a solution holds V and the policy but not Q.
inline constexpr std::size_t kMaxStoredQValues = std::size_t{1} << 25;

/// V*, Q* and an optimal action on the box, indexed by state (row-major, first coordinate
/// slowest).
struct ValueIterationSolution {
  std::size_t dim = 0, actions = 0;
  std::int64_t cap = 0;
  double gamma = 0;
  std::vector<double> v;  ///< V*(x)
  /// Q*(x, a) at [index(x) * actions + a]; empty for boxes past kMaxStoredQValues pairs.
  std::vector<double> q;
  std::vector<std::uint32_t> policy;  ///< argmax_a Q*(x, a), lowest index among ties
  /// Sweeps over the box (each visits every state once).
  std::int64_t iterations = 0;
  /// gamma / (1 - gamma) * last sup-norm change: bounds |V - V*| (0 for a finite horizon).
  double error_bound = 0;
  /// Average-reward solutions only (solve_average): the optimal gain g (the average reward per
  /// step; for a linear reward -g is the average holding cost), and v holds the bias h with
  /// h(0) = 0. NaN for discounted solutions.
  double gain = std::numeric_limits<double>::quiet_NaN();
  /// Certified bounds on the optimal gain of the truncated MDP: min and max over the box of
  /// (T h - h) for the h returned (Odoni's bounds); gain is their midpoint.
  double gain_lower = std::numeric_limits<double>::quiet_NaN();
  double gain_upper = std::numeric_limits<double>::quiet_NaN();
  /// The per-class lost-job charges the rewards included (empty for LostJobs::kBlock).
  std::vector<double> lost_charges;

  std::size_t num_states() const { return v.size(); }
  /// Index of an in-box integer state; throws stablerl::Error outside the box.
  std::size_t index(State s) const;
  /// Index of the box state nearest to s (coordinates clamped to [0, M] and rounded).
  std::size_t nearest_index(State s) const;
  double value(State s) const { return v[index(s)]; }
  double q_value(State s, std::size_t a) const { return q[index(s) * actions + a]; }
};

/// An upper bound on the bytes solving a truncated model on {0..cap}^d holds: per (state, action)
/// its reward, row start and Q value, per transition 12 bytes (the outcome count of an interior
/// state, the most any state has), per state its values and policy. Computed before anything is
/// allocated; +inf past 1e300.
double box_memory_bound(const Model& truncated_model, std::int64_t cap);

/// Solves the discounted problem on a truncated model; throws stablerl::Error if the model has
/// no explicit transitions, its transitions leave the box, or the box is too large.
ValueIterationSolution solve_discounted(const Model& truncated_model, ValueIterationConfig config);

/// Settings of the average-reward solvers.
struct AverageConfig {
  std::int64_t cap = 50;
  /// Stop when the certified interval [min (T h - h), max (T h - h)] is narrower than
  /// tolerance * max(1, |gain|).
  double tolerance = 1e-9;
  std::int64_t max_iterations = 10000000;  ///< sweeps
  /// Sweeps run on P' = (1 - a) I + a P, r' = a r, which is aperiodic and has the same optimal
  /// policies and gain a g: a guard against periodic chains.
  double aperiodicity = 0.9;
  /// Modified policy iteration: policy-evaluation sweeps after each improving sweep (0: plain
  /// relative value iteration). Evaluation sweeps cost one action per state, not all of them.
  std::int64_t evaluation_sweeps = 10;
  /// Anderson acceleration: how many past iterates are mixed into the next (0: off). Changes
  /// only the number of sweeps, never the certified bounds.
  std::int64_t acceleration_depth = 5;
  /// Optional start: a solution of the same model at a smaller cap, extended to this box by
  /// linear extrapolation along each coordinate. Changes only the number of sweeps.
  const ValueIterationSolution* warm_start = nullptr;
  /// Keep Q (see ValueIterationConfig::store_q).
  bool store_q = true;
  LostJobs lost_jobs = LostJobs::kBlock;
};

/// Average-reward optimum on the truncated box by relative value iteration (reference state 0),
/// the objective of the published queueing tables: Gauss-Seidel sweeps, parallel and
/// independent of the thread count, with modified policy iteration, stopped by certified
/// bounds on the gain. Same requirements as solve_discounted.
ValueIterationSolution solve_average(const Model& truncated_model, AverageConfig config);

/// A policy's average reward with certified bounds (min and max of T_pi h - h).
struct GainBounds {
  double gain = 0, lower = 0, upper = 0;
  std::int64_t sweeps = 0;
};

/// A stationary deterministic policy on the box, as a function of the state.
using BoxPolicy = std::function<std::size_t(State)>;

/// Average reward per step of `policy` on the truncated box (relative value iteration with the
/// action fixed); for a linear reward its negative is the average holding cost.
double evaluate_average(const Model& truncated_model, AverageConfig config,
                        const BoxPolicy& policy);
/// The same with its certified interval.
GainBounds evaluate_average_bounds(const Model& truncated_model, AverageConfig config,
                                   const BoxPolicy& policy);
/// Discounted value V^pi(s) of `policy` at every box state (iterative evaluation).
std::vector<double> evaluate_discounted(const Model& truncated_model, ValueIterationConfig config,
                                        const BoxPolicy& policy);

/// Where ValueIterationPolicy refuses an action that leaves a server without work while a class
/// it can serve holds jobs.
///   kOff         never: the truncated optimum as it is.
///   kEdge        at states on the box's edge (some coordinate >= M) and outside the box, where
///                the truncation distorts the optimum (a full buffer turns arrivals away, so
///                keeping it full can look cheap) and the nearest box state stands in.
///   kEverywhere  at every state.
/// A refused action is replaced by the best action, by Q at the nearest box state, among those
/// that leave the fewest servers without work.
enum class NonIdling { kOff, kEdge, kEverywhere };

/// Acts by the optimal action of the truncated problem at the nearest box state.
class ValueIterationPolicy final : public Policy {
 public:
  explicit ValueIterationPolicy(std::shared_ptr<const ValueIterationSolution> solution);
  /// With a non-idling rule: `truncated_model` is the model the solution solved (its queueing
  /// structure says which actions idle; its transitions give Q where the solution holds none).
  ValueIterationPolicy(std::shared_ptr<const ValueIterationSolution> solution,
                       std::shared_ptr<const Model> truncated_model, NonIdling non_idling);
  ValueIterationPolicy(const ValueIterationPolicy& other);
  ValueIterationPolicy& operator=(const ValueIterationPolicy&) = delete;
  /// Acts by `outside` (a policy of the untruncated model) at states outside the box instead
  /// of by the nearest box state: the truncated optimum says nothing about them, and at a
  /// corner of the box its action is one static priority, which on a network can be an
  /// unstable one (Lu-Kumar). nullptr: the nearest box state.
  void set_outside(std::unique_ptr<Policy> outside);
  std::string name() const override { return "value-iteration"; }
  ParamMap params() const override;
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  const ValueIterationSolution& solution() const { return *solution_; }

 private:
  double q_at(std::size_t box_index, std::size_t a);

  std::shared_ptr<const ValueIterationSolution> solution_;
  std::shared_ptr<const Model> model_;
  NonIdling non_idling_ = NonIdling::kOff;
  std::unique_ptr<Policy> outside_;
  Transitions scratch_;
  std::vector<double> box_state_;
};

}  // namespace stablerl
