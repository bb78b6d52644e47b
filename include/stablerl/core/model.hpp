#pragma once
// The generative-model interface every system implements (DESIGN.md section 4). States are flat
// arrays of doubles of length dim(); a model samples next states in batches into caller-owned
// buffers, so that planners never allocate per sample.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "stablerl/core/params.hpp"
#include "stablerl/core/rng.hpp"
#include "stablerl/core/value_memo.hpp"

namespace stablerl {

class QueueingModel;

/// A read-only view of one state.
using State = std::span<const double>;

/// The interval the reward R(s, a) takes values in (the paper's [0, R_max] when bounded).
struct RewardBounds {
  double lo = 0.0;
  double hi = 1.0;
  bool bounded() const;
  /// R_max of the paper: the width of the interval (rewards can be shifted to [0, R_max]).
  double r_max() const { return hi - lo; }
};

/// The explicit distribution of the next state for one (s, a): prob[i] goes with the state at
/// states[i * dim, (i + 1) * dim). Entries may repeat a next state; probabilities sum to 1.
struct Transitions {
  std::vector<double> prob;
  std::vector<double> states;
  double reward = 0.0;  ///< R(s, a); explicit transitions require a deterministic reward
  /// Expected jobs of each class turned away at a full buffer (empty: none can be), which a
  /// truncated solver may charge for so that blocking is not a way to save holding cost.
  std::vector<double> lost;
  void clear() {
    prob.clear();
    states.clear();
    lost.clear();
  }
  std::size_t size() const { return prob.size(); }
};

/// Sums over a batch of draws of (s, a) (Model::sample_value_sums): of the rewards R(s, a) and
/// of the next states' values max_a' R(s', a').
struct SampleSums {
  double reward = 0.0;
  double value = 0.0;
  /// n rewards r added one by one, in draw order: what the default sums of n drawn rewards of
  /// R(s, a) = r come to, bit for bit (n * r may differ in its last bit).
  static double repeated(double r, std::size_t n) {
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) sum += r;
    return sum;
  }
};

/// Work space for n draws (Model::sample_value_sums): next[0, n * dim()), rewards[0, n) and a
/// scratch list of transitions. Pointers passed by reference, so that a call whose model never
/// touches them loads nothing (a 16-byte load of a span the caller stored as two 8-byte halves
/// stalls on store forwarding: 16% of a call on two_queue, measured).
struct SampleWork {
  double* next = nullptr;
  double* rewards = nullptr;
  Transitions* scratch = nullptr;
  /// Where the model may keep the values of a state's outcomes between calls (nullptr: none).
  ValueMemo* memo = nullptr;
};

/// Per-step bounds on how the state can change: s'_k - s_k lies in [-down[k], up[k]] for every
/// coordinate and sum_k (s'_k - s_k) in [-total_down, total_up], for every state, action and
/// outcome. The grid oracle's cost and memory bounds count the lattice points within reach.
struct StepBounds {
  std::vector<double> up, down;
  double total_up = 0, total_down = 0;
};

/// A Markov decision process given as a generative model.
class Model {
 public:
  virtual ~Model() = default;

  /// Registry name, e.g. "two_queue".
  virtual std::string name() const = 0;
  /// Every parameter value in use, defaults included; registry().create(name(), params())
  /// rebuilds an identical model.
  virtual ParamMap params() const = 0;

  /// Dimension d of the state.
  virtual std::size_t dim() const = 0;
  /// Number of actions |A|.
  virtual std::size_t num_actions() const = 0;
  /// Human-readable name of action a, e.g. "serve1".
  virtual std::string action_name(std::size_t a) const = 0;
  /// Bounds of R(s, a) over all states and actions.
  virtual RewardBounds reward_bounds() const = 0;

  /// Writes n next states of (s, a) to next[0, n * dim()) and the n rewards R(s, a) to
  /// rewards[0, n). Draws only from rng.
  virtual void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                      std::span<double> rewards) const = 0;

  /// True when R(s, a) is a deterministic function of (s, a); reward() is then valid, and
  /// planners may skip drawing next states whose values are never used.
  virtual bool deterministic_reward() const { return false; }
  /// R(s, a), where deterministic_reward().
  virtual double reward(State s, std::size_t a) const;
  /// True where R(s, a) does not depend on a (a holding cost): max_reward(s) is then
  /// reward(s, a) for every a, and a view that maps actions (WorkConservingModel) may hand its
  /// values to the model it maps onto.
  virtual bool reward_ignores_action() const { return false; }
  /// max_a R(s, a), where deterministic_reward(): the value of a node one step above the
  /// oracle's leaves. Models whose reward ignores the action override it to skip the loop.
  virtual double max_reward(State s) const;
  /// max_reward of n states at once: out[i] = max_reward(state i) for the state at
  /// states[i * dim(), (i + 1) * dim()), i < n (the oracle's last level before its leaves,
  /// one call per batch of children). The default loops over max_reward; models override it
  /// only with the same values, bit for bit.
  virtual void max_rewards(std::span<const double> states, std::size_t n,
                           std::span<double> out) const;

  /// The explicit next-state distribution, where the model offers it (returns false if not).
  virtual bool transitions(State s, std::size_t a, Transitions& out) const;
  /// Whether transitions() is available.
  virtual bool has_transitions() const { return false; }
  /// Draws n next states of (s, a) into next and rewards as sample() does, from the law of
  /// transitions() with one uniform each through its inverse CDF (inverse_cdf_pick): the same
  /// distribution as sample() up to the rounding of the outcome probabilities, another use of
  /// the stream, and one generator output per sample where sample() may draw several (three
  /// on two_queue). `scratch` holds the transitions in between (its contents afterwards are
  /// unspecified). Requires explicit transitions and a deterministic reward (throws otherwise,
  /// naming one_uniform); the transitions are checked as untrusted input before a sample is
  /// written. The default calls transitions() once; models with tabulated outcomes
  /// override it with the same draws, bit for bit.
  virtual void sample_one_uniform(State s, std::size_t a, std::size_t n, Rng& rng,
                                  std::span<double> next, std::span<double> rewards,
                                  Transitions& scratch) const;
  /// The oracle's level above its leaves in one call: draws n next states of (s, a) from rng
  /// exactly as sample() (or sample_one_uniform() when `one_uniform`) would, and returns the
  /// sums over the n draws, in draw order from 0, of their rewards R(s, a) and of
  /// max_reward(next state). Requires a deterministic reward. `work` is sample()'s work space
  /// (its contents afterwards are unspecified). The default draws the states and calls
  /// max_rewards; models that can read a next state's value off its outcome override it with
  /// the same sums, bit for bit, without writing the states.
  virtual SampleSums sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                       bool one_uniform, const SampleWork& work) const;
  /// Throws stablerl::Error naming `field` unless the model has explicit transitions and a
  /// deterministic reward, which sample_one_uniform and outcome counts require.
  void require_explicit_transitions(const std::string& field) const;
  /// Where, on integer states, the moves s' - s and their probabilities depend on s only near
  /// the boundary: a width w >= 1 such that two states whose coordinates agree wherever either
  /// lies below w or within w of the buffer cap have the same move distribution for every
  /// action. 0 (the default) when the model makes no such claim. Queueing models with constant
  /// rates have one; the box solvers then generate transitions from one template per boundary
  /// pattern instead of storing them per state (and check the claim while building).
  virtual int boundary_width() const { return 0; }

  /// The queueing structure (classes, servers, rates, routing, truncation) where the model is
  /// a queueing system, else nullptr: what the classic rules and truncated value iteration need
  /// (stablerl/models/queueing.hpp).
  virtual const QueueingModel* queueing() const { return nullptr; }
  /// Whether states are integer vectors (queue lengths): snapping with eps = 1 is then exact.
  virtual bool integer_states() const { return false; }

  /// A bound nu' on |s'_i - s_i| over every coordinate, state, action and outcome, where the
  /// model has one (Condition 2's bounded increments); the grid oracle's cost bound uses it.
  virtual std::optional<double> increment_bound() const { return std::nullopt; }
  /// Tighter per-coordinate and total bounds where the model knows them; the default derives
  /// them from increment_bound() (nullopt without one).
  virtual std::optional<StepBounds> step_bounds() const;
  /// An upper bound on the distinct states within `steps` steps of any one state, where the
  /// model can count them (e.g. the distinct sums of its per-step moves); nullopt otherwise.
  virtual std::optional<double> reachable_states(std::int64_t) const { return std::nullopt; }

  /// The state runs start from unless told otherwise.
  virtual std::vector<double> initial_state() const;
  /// Whether s is in the state space (right length, admissible values).
  virtual bool valid_state(State s) const;

  /// A Lyapunov function for diagnostics, where the model knows one (default ||s||_2).
  virtual std::optional<double> lyapunov(State s) const;
  /// The norm used by stability tests such as ||s_t|| >= log^2 t (default ||s||_2).
  virtual double norm(State s) const;
};

/// The largest magnitude an initial state's coordinate may have, in every front end: beyond 2^53
/// a double no longer counts jobs by ones (q + 1 == q), and 1e15 stays well inside.
inline constexpr double kMaxInitialCoordinate = 1e15;

/// Throws stablerl::Error naming `field` unless s is a state of m (valid_state) whose
/// coordinates are at most kMaxInitialCoordinate in magnitude: the guard on every initial state.
void check_initial_state(const Model& m, State s, const std::string& field);

/// m.transitions(s, a, out), read as untrusted input: throws stablerl::Error naming
/// transitions where the model gives none or lists next states that do not match its outcomes
/// (one of dim() coordinates each).
void explicit_transitions(const Model& m, State s, std::size_t a, Transitions& out);

/// ||s||_1 and ||s||_2.
double l1_norm(State s);
double l2_norm(State s);

}  // namespace stablerl
