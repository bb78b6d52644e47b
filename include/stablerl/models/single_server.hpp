#pragma once
// K queues sharing one server in discrete time (the paper's motivating example for K = 2).
//
// Slot semantics (DESIGN.md section 4). The action a picks the queue to serve from the state
// q at the start of the slot. With slot order `service-first` (default): if q_a > 0, one job of
// queue a completes with probability mu_a; then every queue k receives one arrival with
// probability lambda_k; an arrival joins after service, so it can be served from the next slot.
// With `arrivals-first` the arrivals join first and the server works on q_a plus its arrival.
// With a finite buffer M (and in truncated models) an arrival to a queue holding M jobs is lost.
// Random numbers per sample: one uniform for the service, then one per queue for arrivals.
//
// Reward R(s, a) depends on s only: `bounded` 1/(1 + sum_k c_k q_k) in (0, 1] (the paper's
// setting) or `linear` -sum_k c_k q_k (holding cost).

#include <cstdint>
#include <string>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/models/queue_params.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl {

/// Parameters of a single-server system; every vector has one entry per queue.
struct SingleServerParams {
  std::vector<double> lambda{0.3, 0.3};  ///< arrival probability per slot, each in (0, 1]
  std::vector<double> mu{0.9, 0.9};      ///< completion probability when served, each in (0, 1]
  std::vector<double> cost{};            ///< holding costs c_k > 0; empty means all 1
  RewardKind reward = RewardKind::kBounded;
  SlotOrder slot_order = SlotOrder::kServiceFirst;
  std::vector<double> init{};  ///< initial queue lengths (nonnegative integers); empty = zeros
  std::int64_t buffer = 0;     ///< 0: unbounded; M >= 1: arrivals to a queue of M jobs are lost
};

/// K queues, one server; actions "serve1".."serveK".
class SingleServer final : public Model, public QueueingModel {
 public:
  /// The typed parameters, with the defaults taken from `defaults` (two_queue's are
  /// SingleServerParams{}); the constructor checks its struct against the same ranges.
  static ParamSchema schema(const SingleServerParams& defaults);

  /// Validates every parameter (throws stablerl::Error naming it). registry_name is what
  /// name() reports ("single_server" or "two_queue").
  explicit SingleServer(SingleServerParams p, std::string registry_name = "single_server");

  std::string name() const override { return name_; }
  ParamMap params() const override;
  std::size_t dim() const override { return k_; }
  std::size_t num_actions() const override { return k_; }
  std::string action_name(std::size_t a) const override;
  RewardBounds reward_bounds() const override;
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override;
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override;
  double max_reward(State s) const override { return reward(s, 0); }  // R depends on s only
  bool reward_ignores_action() const override { return true; }
  /// reward(s, 0) of each state, with the per-queue loop unrolled for up to four queues.
  void max_rewards(std::span<const double> states, std::size_t n,
                   std::span<double> out) const override;
  bool transitions(State s, std::size_t a, Transitions& out) const override;
  /// Model::sample_one_uniform's draws, bit for bit, from per-action tables of the outcomes'
  /// running sums and moves (up to four queues; more take the default).
  void sample_one_uniform(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                          std::span<double> rewards, Transitions& scratch) const override;
  /// Model::sample_value_sums's sums, bit for bit, from the same draws: each draw's outcome
  /// (its Bernoulli bits, or with one_uniform its tabulated outcome) indexes the values of the
  /// 2^(K+1) next states, formed once per (s, a), or taken from work.memo where it holds them.
  /// Up to three queues with the model's own draws, four with one_uniform; more take the
  /// default.
  SampleSums sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng, bool one_uniform,
                               const SampleWork& work) const override;
  bool has_transitions() const override { return k_ <= kMaxExplicitQueues; }
  /// One arrival per queue and one service per slot.
  int boundary_width() const override { return 1; }
  bool integer_states() const override { return true; }
  const QueueingModel* queueing() const override { return this; }
  std::optional<double> increment_bound() const override { return 1.0; }
  /// Each queue moves by one at most; the total rises by the arrivals, falls by one service.
  std::optional<StepBounds> step_bounds() const override;
  std::vector<double> initial_state() const override;
  bool valid_state(State s) const override;

  // QueueingModel: one server that serves queue a under action a; it has no idle action.
  std::size_t num_classes() const override { return k_; }
  std::size_t num_servers() const override { return 1; }
  double service_rate(std::size_t, std::size_t k) const override { return p_.mu[k]; }
  double arrival_rate(std::size_t k) const override { return p_.lambda[k]; }
  double holding_cost(std::size_t k) const override { return cost_[k]; }
  double routing(std::size_t, std::size_t) const override { return 0.0; }
  int served_class(std::size_t a, std::size_t) const override { return static_cast<int>(a); }
  std::size_t action_for(std::span<const int> per_server) const override;
  std::unique_ptr<Model> truncated(std::int64_t cap) const override;

  /// The offered load sum_k lambda_k / mu_k; the system is stabilisable iff it is below 1.
  double load() const;
  const SingleServerParams& parameters() const { return p_; }
  /// c_k, with the default of 1 filled in.
  const std::vector<double>& costs() const { return cost_; }

  /// Beyond this many queues the 2^K-outcome explicit distribution is not offered.
  static constexpr std::size_t kMaxExplicitQueues = 16;

 private:
  SingleServerParams p_;
  std::string name_;
  std::size_t k_;
  std::vector<double> cost_;
  std::vector<std::uint64_t> lambda_bits_, mu_bits_;  // bernoulli_threshold of each rate
  // One slot's outcomes under each action (with explicit transitions): their probability, the
  // queues with an arrival (bit k) and whether the served queue completes a job.
  struct SlotOutcome {
    double prob;
    std::uint64_t arrivals;
    bool completes;
  };
  std::vector<std::vector<SlotOutcome>> outcomes_;  // empty: too many, enumerated per call
  // The same tables laid out for transitions() without a buffer, where no arrival is lost: per
  // action the probabilities, the arrivals as 0/1 per queue (outcome-major) and the completions
  // as 0/1.
  std::vector<std::vector<double>> outcome_prob_, outcome_arrivals_, outcome_completes_;
  // Per action, for sample_one_uniform on up to four queues: the running sums of outcome_prob_
  // but the last (the total), padded to 2^(K+1) - 1 with 2, and their guide (build_guide,
  // stablerl/core/inverse_cdf.hpp); the picked outcome's moves are outcome_arrivals_ and
  // outcome_completes_.
  struct OutcomePick {
    std::vector<double> sums;
    std::vector<std::uint8_t> guide;
  };
  std::vector<OutcomePick> picks_;  // empty: the default sample_one_uniform
  // sample_value_sums's values of the next states of (s, a): per pattern of the model's own
  // draws, or per tabulated outcome with one_uniform.
  void next_values(State s, std::size_t a, bool one_uniform, double* value) const;
  // Calls f(outcome) for each outcome of positive probability under action a, in table order.
  template <class F>
  void for_each_slot_outcome(std::size_t a, F&& f) const;
  // Writes outcome e's next state from s to q; arrivals a full buffer turns away add e.prob to
  // lost.
  void apply_slot_outcome(State s, std::size_t a, const SlotOutcome& e, double* q,
                          double* lost) const;
};

}  // namespace stablerl
