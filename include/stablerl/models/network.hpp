#pragma once
// A multiclass queueing network (NetworkSpec) as a generative model.
//
// Action: every server picks one class it can serve, or idles; actions are the product over
// servers, named like "s1:k4,s2:idle". Several servers may pick one class; each completes a job
// only while jobs remain (servers are taken in order).
//
// Slotted time (DESIGN.md section 4): services act on the state at the start of the slot; a
// served nonempty class completes one job with probability mu[s][k], which then joins its next
// class (or leaves); every class receives an external arrival with probability lambda_k; routed
// and arriving jobs can be served from the next slot. With slot order arrivals-first the
// external arrivals join before service.
// Uniformized time: each step is exactly one event of a continuous-time network, an arrival to k
// with probability lambda_k / B or a service token of (s, k) with probability mu[s][k] / B (B =
// the sum of every rate unless the spec names a larger one), else nothing; a token moves a job
// only if server s serves class k and the buffer holds a job for it (each server works on its
// own job: with j servers before s also on class k, more than j jobs). Per-step averages are
// then the continuous-time time averages.
// With a cap M (truncated models) an external arrival to a buffer holding M jobs is blocked and a
// job routed into a full buffer is lost, so the state stays in the box {0..M}^K.
//
// Random numbers per slotted sample: one uniform per non-idle server, one more per non-idle
// server whose class has a random route, then one per class with lambda_k > 0. Per uniformized
// sample: one uniform for the event, one more for a random route.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/models/network_spec.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl {

class Network final : public Model, public QueueingModel {
 public:
  /// registry_name and registry_params are what name() and params() report (so that the
  /// registry can rebuild the model); buffer 0 means unbounded.
  Network(NetworkSpec spec, std::string registry_name, ParamMap registry_params,
          std::int64_t buffer = 0);

  std::string name() const override { return registry_name_; }
  ParamMap params() const override { return registry_params_; }
  std::size_t dim() const override { return k_; }
  std::size_t num_actions() const override { return actions_; }
  std::string action_name(std::size_t a) const override;
  RewardBounds reward_bounds() const override;
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override;
  /// Model::sample_value_sums's sums, bit for bit, from the same draws, for networks whose
  /// draws move the state deterministically (no drawn route): each draw's event (uniformized)
  /// or its completions and arrivals (slotted, with a memo and up to 6 of them) index the
  /// values of the outcomes' next states, formed once per (s, a) or taken from work.memo.
  /// Others take the default.
  SampleSums sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng, bool one_uniform,
                               const SampleWork& work) const override;
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override;
  double max_reward(State s) const override { return reward(s, 0); }
  bool reward_ignores_action() const override { return true; }
  bool transitions(State s, std::size_t a, Transitions& out) const override;
  bool has_transitions() const override { return true; }
  /// The most jobs a step can add to or take from one class (slotted), or the most servers
  /// that can serve one class (uniformized: each serves its own job).
  int boundary_width() const override;
  bool integer_states() const override { return true; }
  const QueueingModel* queueing() const override { return this; }
  std::optional<double> increment_bound() const override;
  /// From the structure: arrivals, the servers that feed or drain each class, the exits.
  std::optional<StepBounds> step_bounds() const override;
  /// The distinct sums of `steps` moves (an arrival, or a service moving a job from class k to
  /// a next class or out): the counts of each kind of move determine the state (finite buffers
  /// add lost jobs as moves, so they give nullopt).
  std::optional<double> reachable_states(std::int64_t steps) const override;
  std::vector<double> initial_state() const override;
  bool valid_state(State s) const override;

  // QueueingModel.
  std::size_t num_classes() const override { return k_; }
  std::size_t num_servers() const override { return spec_.num_servers(); }
  double service_rate(std::size_t s, std::size_t k) const override {
    return spec_.servers[s].mu[k];
  }
  double arrival_rate(std::size_t k) const override { return spec_.classes[k].lambda; }
  double holding_cost(std::size_t k) const override { return spec_.classes[k].cost; }
  double routing(std::size_t k, std::size_t j) const override { return spec_.classes[k].route[j]; }
  int served_class(std::size_t a, std::size_t s) const override { return choice(a, s); }
  /// Throws if a server cannot serve its class or the choices break an exclusive group.
  std::size_t action_for(std::span<const int> per_server) const override;
  bool independent_servers() const override { return spec_.exclusive.empty(); }
  std::unique_ptr<Model> truncated(std::int64_t cap) const override;
  /// Uniformized: the event rate B (steps per unit time); slotted: 1.
  double time_scale() const override;
  /// Uniformized time without a buffer cap.
  bool one_event_per_step() const override {
    return spec_.time == TimeModel::kUniformized && cap_ == 0;
  }

  const NetworkSpec& spec() const { return spec_; }
  /// The class server s works on under action a, or -1 when it idles.
  int choice(std::size_t a, std::size_t s) const { return choices_[a * spec_.num_servers() + s]; }
  /// Classes server s can serve, in class order.
  const std::vector<int>& servable(std::size_t s) const { return servable_[s]; }

  static constexpr std::size_t kMaxActions = 1 << 16;

 private:
  // One step's outcome: per server whether it completes and where the job goes (-1: it
  // leaves), per class whether a job arrives (slotted); or one event and its target
  // (uniformized).
  struct Outcome {
    std::vector<char> success;
    std::vector<int> target;
    std::vector<char> arrival;
    int event = -1;
  };
  /// Writes the next state; where `lost` is given, adds there the jobs each class turned away
  /// at a full buffer.
  void apply(State s, std::size_t a, const Outcome& o, double* out, double* lost = nullptr) const;
  int draw_route(std::size_t k, Rng& rng) const;
  // Slotted: calls emit(p) with o set to each outcome of action a of positive probability p,
  // in a fixed order, until emit returns false.
  template <class F>
  void for_each_slot_outcome(std::size_t a, Outcome& o, F&& emit) const;
  void tabulate_slot_outcomes();  // fills slot_* when they fit
  // Slotted samples of (s, a) with up to kFastDraws servers and arriving classes: the same
  // draws and next states as an Outcome through apply(), bit for bit, from tables built once
  // (0.6 to 0.9x the time per sample on lu_kumar, by core).
  void sample_slotted(State s, std::size_t a, std::size_t n, Rng& rng, double* next) const;
  static constexpr std::size_t kFastDraws = 64;
  // Uniformized samples of (s, a) with up to kFastDraws classes: apply()'s event from a table
  // per (action, event), bit for bit, without a branch on the event but the drawn route's.
  void sample_uniformized(State s, std::size_t a, std::size_t n, Rng& rng, double* next) const;
  // sample_value_sums's values of the next state of each event of (s, a), as sample_uniformized
  // writes it; false (nothing written) where an event's route is drawn.
  bool event_values(State s, std::size_t a, double* value) const;
  // The same for slotted networks: the value of the next state of each outcome of sample_slotted
  // (bit j: working server j completes; bit serving + j: arrival j), false where a route is drawn.
  bool slot_values(State s, std::size_t a, double* value) const;
  // sample_value_sums for slotted networks: sample_slotted's draws read as their outcome.
  SampleSums slotted_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                const SampleWork& work) const;
  // Event e under action a (e = the events' count: nothing happens): the class a job leaves
  // (k_, a scratch slot, where none), the count it must exceed (ahead_; -inf for an arrival,
  // +inf for a token its server does not work on), the class a job joins (k_ where none), and
  // the class whose route is drawn (-1 where none; drawn for every token of such a class,
  // worked on or not, as Outcome draws it).
  struct EventMove {
    int leaves;
    double above;
    int joins, route;
  };
  std::vector<EventMove> event_moves_;  // actions x (events + 1)
  struct ServeDraw {
    int k;           // the class a working server serves
    double success;  // bernoulli_threshold(mu): its completion, exact as a double
    int next;        // fixed_next_[k]: the class its job joins, -1 none, -2 drawn
  };
  std::vector<ServeDraw> serve_draws_;                 // per action, in server order
  std::vector<std::size_t> serve_first_;               // actions + 1 offsets
  std::vector<std::pair<int, double>> arrival_draws_;  // class with lambda > 0, threshold
  // q = s (k_ + 1 entries, the last a scratch class) after event move m, its job joining `joins`
  // below the buffer cap.
  void move_event(State s, const EventMove& m, int joins, double cap, double* q) const;
  // out = s after one slot whose working servers (serve[0, serving)) complete where done[j] is
  // 1 (zeroed where the class was empty), their jobs joining target[j] (< 0: none), and arrival
  // j arrives where arrived[j] is 1.
  void apply_slot(State s, const ServeDraw* serve, std::size_t serving, double* done,
                  const int* target, const double* arrived, double cap, bool arrivals_first,
                  double* out) const;

  NetworkSpec spec_;
  std::string registry_name_;
  ParamMap registry_params_;
  std::int64_t cap_;
  std::size_t k_, actions_;
  std::vector<std::vector<int>> servable_;
  std::vector<int> choices_;              // actions x servers
  std::vector<int> ahead_;                // actions x servers: earlier servers on the same class
  std::vector<double> cost_;              // c_k, for queue_reward
  std::vector<long> compact_;             // mixed-radix index -> action, -1 if not allowed
  std::vector<int> fixed_next_;           // deterministic next class, -1 exit, -2 random route
  std::vector<double> event_cumulative_;  // uniformized: cumulative rates / B
  struct UniformEvent {
    double prob;
    int event, target;  // Outcome::event and target[0]
  };
  std::vector<UniformEvent> events_;  // uniformized: the explicit distribution's entries
  // The entries of positive probability decoded for transitions() without a buffer: the class
  // a job joins (an arrival, or the served job's next class; -1 none) and, for a service token,
  // the class and server it is for (-1 otherwise).
  struct LiveEvent {
    int joins, served, server;
  };
  std::vector<double> live_prob_;
  std::vector<LiveEvent> live_events_;
  // Slotted: each action's outcomes, those of action a at [slot_begin_[a], slot_begin_[a + 1])
  // (empty: too many to keep, enumerated per call).
  std::vector<std::size_t> slot_begin_;
  std::vector<double> slot_prob_;
  std::vector<Outcome> slot_outcomes_;
  // Without a buffer, the same outcomes as short programs for transitions(): per outcome the
  // number of arriving classes and the classes, then the number of completing servers and a
  // (class served, class joined or -1) pair for each, in server order; outcome i's program
  // starts at slot_code_[slot_code_begin_[i]]. Empty with a buffer or past kFastDraws servers.
  std::vector<int> slot_code_;
  std::vector<std::size_t> slot_code_begin_;
};

}  // namespace stablerl
