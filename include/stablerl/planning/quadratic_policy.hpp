#pragma once
// Policies greedy with respect to a quadratic function of the state, and a search for the
// quadratic that makes such a policy cheapest.
//
// A quadratic h(s) = sum_i a_i s_i + sum_{i <= j} B_ij s_i s_j names a policy: at s take the
// action that minimises the expected h of the next state, sum_s' P(s' | s, a) h(s'), computed
// exactly from Model::transitions. The family holds the classic rules of queueing networks as
// points or close to them: h = sum_k q_k^2 / 2 is to first order MaxWeight's (the drift of the
// quadratic Lyapunov function, with the downstream queues entering as in back-pressure; the
// exact expectation adds second-order terms), h = sum_k c_k q_k^2 its cost-weighted form, a
// linear h = sum_k w_k q_k with B = 0 exactly the index rule argmax_k w_k mu_k (c-mu when
// w = c), and a linear h with widely spread weights a static priority. Between them lie
// switching curves, which is what optimal policies of small networks look like (the N-model's
// server 2 helps class 1 only above a threshold).
//
// policy-search finds the coefficients by the cross-entropy method (Rubinstein and Kroese 2004;
// Szita and Lorincz 2006 for policy search): each round draws a population of coefficient
// vectors from a Gaussian, simulates each for T steps on one common stream (on a uniformized
// network the event sequence is then the same for every candidate, so their average costs
// differ only by what the policies did), and refits the Gaussian to the best fifth. The
// Gaussian's covariance is full and refitted from the old mean, as CMA-ES's rank-mu update
// (Hansen 2016): a server's switching curve is one linear combination of several coefficients,
// so the good policies lie along ridges that a diagonal Gaussian crosses but cannot follow (on
// criss_cross_bh, paired with the optimum's policy over 16 runs, the diagonal search ends
// 0.13 +- 0.07 jobs above the optimum's 15.14 and the full one at -0.002 +- 0.097). It trains
// before the run, like q-learning, and acts frozen; unlike a table it acts at every state.
//
// Two things make the search see what it optimises. Each candidate's score is its average cost
// with shadow functions as control variates (stablerl/core/shadow_average.hpp): the plain
// average of 100,000 heavy-traffic events is noisier than the differences between good
// candidates. And the trained h is trusted only where the search's paths went: beyond the
// largest ||s||_1 of the start's validation run the policy acts by the start's h, which keeps it
// stable wherever the start is (a quadratic fitted to the bulk of the states can be unstable far
// out: on dg_reentrant_6 one lets 300 jobs of class 4 grow to ~1000 in 30,000 events).

#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {

/// h(s) = linear . s + sum_{i <= j} quadratic[idx(i, j)] s_i s_j, the upper triangle of B
/// row by row: (0,0), (0,1), ..., (0,d-1), (1,1), ..., (d-1,d-1).
struct QuadraticValue {
  std::vector<double> linear;
  std::vector<double> quadratic;

  /// d + d (d + 1) / 2: the number of coefficients of a quadratic on d coordinates.
  static std::size_t num_coefficients(std::size_t d) { return d + d * (d + 1) / 2; }
  std::size_t dim() const { return linear.size(); }
  double operator()(State s) const;
  /// linear followed by quadratic.
  std::vector<double> coefficients() const;
  /// The inverse of coefficients(); throws stablerl::Error unless the length is
  /// num_coefficients(d).
  static QuadraticValue from_coefficients(std::size_t d, const std::vector<double>& c);
  /// sum_k w_k s_k^2: B diagonal, no linear part.
  static QuadraticValue diagonal(const std::vector<double>& w);
};

/// A second h for the states far out: where ||s||_1 > level the policy is greedy in h instead.
struct OutsideValue {
  QuadraticValue h;
  double level = INFINITY;
};

class ServerGreedy;

/// How a quadratic policy values actions.
enum class GreedyMethod {
  /// In closed form where that is exact (one event per step and one server per class: each
  /// server's own argmin from h's gradient, O(d^2) a decision), else as kOutcomes.
  kAuto,
  /// Every action's explicit transitions (the outcomes enumerated), everywhere.
  kOutcomes,
  /// In closed form; the policy refuses (stablerl::Error) a model where that is not exact.
  kClosedForm,
};

/// The method a word names (auto, closed-form, outcomes: the greedy parameter), or nullopt.
std::optional<GreedyMethod> parse_greedy_method(std::string_view word);
/// The word for a method, which parse_greedy_method reads back.
const char* greedy_method_name(GreedyMethod method);

/// Acts by argmin_a E[h(s') | s, a] (ties: the lowest action), by the outside h where ||s||_1
/// passes its level. `model` (and `view`, when given: the policy acts through it) must outlive
/// it and must have transitions.
class QuadraticPolicy final : public Policy {
 public:
  QuadraticPolicy(const Model& model, QuadraticValue h, std::string name, ParamMap params,
                  std::shared_ptr<const WorkConservingModel> view = nullptr,
                  std::optional<OutsideValue> outside = std::nullopt,
                  GreedyMethod method = GreedyMethod::kAuto);
  ~QuadraticPolicy() override;
  std::string name() const override { return name_; }
  ParamMap params() const override { return params_; }
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;
  /// The action at s (what decide returns), for callers without streams.
  std::size_t act(State s);
  /// The explicit distribution of the next state under the action the last act() returned
  /// (empty where no action valued below infinity, or where it was valued in closed form).
  const Transitions& chosen_transitions() const { return chosen_; }
  const QuadraticValue& value() const { return h_; }
  const std::optional<OutsideValue>& outside() const { return outside_; }

 private:
  const Model& model_;
  std::shared_ptr<const WorkConservingModel> view_;
  QuadraticValue h_;
  std::optional<OutsideValue> outside_;
  std::string name_;
  ParamMap params_;
  GreedyMethod method_;
  std::unique_ptr<ServerGreedy> closed_form_;  // where kAuto finds it exact
  Transitions scratch_, chosen_;
  std::vector<std::size_t> seen_;
};

/// Outcome evaluations (each about one evaluation of h) one decision of a quadratic policy
/// costs on `model` with `method`: the closed form's terms where it applies, else the explicit
/// transitions of every action at the state with one job in each coordinate.
double quadratic_decision_cost(const Model& model, GreedyMethod method);

/// How policy-search trains.
struct PolicySearchConfig {
  std::int64_t rounds = 12;
  std::int64_t population = 50;
  std::uint64_t train_steps = 100000;  ///< steps per candidate, after a warm-up of a tenth
  std::uint64_t seed = 1;
  /// Score each candidate by its average reward with shadow-function control variates
  /// (stablerl/core/shadow_average.hpp: Henderson, Meyn and Tadic 2003) instead of the plain
  /// path average (the validation runs too): 13 and 38 times less noise in the paired
  /// differences on dg_reentrant_6 and criss_cross_ih, so the search can rank candidates that
  /// differ by a fraction of a percent.
  bool shadow = true;
  /// Candidates (and the result) act by the start's h where ||s||_1 passes the largest level
  /// of the start's validation run: a quadratic trained on the states a good policy visits
  /// says nothing about the others, and on dg_reentrant_6 the trained h alone lets queues grow
  /// from 300 jobs while the start drains them; with the start outside, the policy is stable
  /// wherever the start is.
  bool fallback = true;
  /// The fallback's level, as a multiple of the start's validation peak (> 0).
  double fallback_scale = 1.0;
  /// The Gaussian's initial standard deviation, relative to the start's scale S = max_k |B_kk|
  /// (for a linear start, max_k |a_k| / max(1, m), m the start's mean ||s||_1): spread x
  /// max(|coefficient|, S) for the quadratic part, spread x max(1, m) x S for the linear part.
  double spread = 0.3;
  /// Independent searches from the start, search k on the streams of seed + k (its candidates
  /// and rounds; k = 0 is the search of `seed`), every one's finalists valued on the one
  /// validation stream of `seed`: the result is the best of all of them and the start. Costs
  /// restarts times the rounds.
  std::int64_t restarts = 1;
  static constexpr std::int64_t kMaxRestarts = 64;
  /// Steps of each validation run (the start's, each finalist's), after a warm-up of a tenth;
  /// 0: 4 x train_steps. Longer runs read a network that fills slowly from empty closer to its
  /// steady state, which is what the choice among restarts needs.
  std::uint64_t validation_steps = 0;
  /// Further validation runs of the start and of every finalist, each of validation_steps on
  /// validation streams 1..R (stream 0 is the first; rerun j of every one of them replays the
  /// same events, as the first run does), and the result is the one with the
  /// best mean over its runs. One stream's reading of a finalist can be off by more than the
  /// gaps between finalists (on dg_reentrant_6 by 0.64 over 2,000,000 steps, README).
  std::int64_t validation_reruns = 0;
  static constexpr std::int64_t kMaxValidationReruns = 64;
  /// How the candidates (and the result) value actions.
  GreedyMethod method = GreedyMethod::kAuto;
  /// Throws stablerl::Error naming the first setting out of its range.
  void validate() const;
  /// Polled every 1024 steps of every simulation: once set, the search throws
  /// stablerl::Interrupted.
  const std::atomic<bool>* stop = nullptr;
  /// Called after every round of every restart and after the validation runs.
  TrainingCallback progress;
};

/// The recommended `planner`: policy-search with four times its candidates per round (200),
/// two independent searches and validation runs of 2,000,000 steps. On dg_reentrant_6 the
/// rounds' elite is chosen mostly by the noise of one path per candidate; more candidates per
/// round on paths as long, and the better of two searches read on long runs, move it from 3.3%
/// below the best static priority (policy-search's defaults, mean over 8 trainings) to 5.1%
/// (mean over 4), at about 8 times the training (README).
PolicySearchConfig planner_config();

/// What policy-search found.
struct PolicySearchResult {
  QuadraticValue value;
  /// The start beyond the level where config.fallback is set (nullopt otherwise).
  std::optional<OutsideValue> outside;
  double start_reward = 0;  ///< the start's average reward per step on the validation stream
  /// The result's, on the same stream (with validation_reruns: its mean over its runs).
  double final_reward = 0;
  std::int64_t evaluations = 0;
  /// Rounds whose best fifth all finished (below the divergence limit) and refitted the
  /// Gaussian; 0 means the search never moved from its start.
  std::int64_t refits = 0;
  /// One entry per round of every search, restart 0's rounds first: the round's best score,
  /// its middle-ranked one (for an even population the lower of the two middle scores), both
  /// -infinity for a candidate that diverged, and the Gaussian's spread after the round: the
  /// root mean square over the coefficients of sd_k over its value at the start (it stays near
  /// 1 while the elite is chosen mostly by noise, and falls as the search converges).
  std::vector<double> round_best, round_median, round_spread;
  /// Each finalist's validation reward, in order: restart k's last mean, then its last round's
  /// best (-infinity for one that is not finite). Without validation_reruns the result is the
  /// best of these and the start.
  std::vector<double> finalist_rewards;
  /// With validation_reruns: the start's and each finalist's mean over all its validation
  /// runs (NaN where there are none, -infinity for a finalist that is not finite).
  double start_mean = NAN;
  std::vector<double> finalist_means;
};

/// Cross-entropy search over h from `start` on `model`, acting through `view` where given (as
/// the trained policy will);
/// each candidate's average reward over config.train_steps (after a warm-up of a tenth, with
/// control variates where config.shadow is set) is its score, candidates whose ||s||_1 passes a
/// divergence limit (20 x the start's mean level, at least 1000 and twice the initial state's),
/// with a coefficient that is not finite, or (with shadow) whose control variates' fit failed
/// (ShadowAverage::Reading) score -infinity. The result is whichever of the start, the
/// last Gaussian's mean and the last round's best (of every restart) scores higher on a
/// validation stream of validation_steps (4 x train_steps by default), so it is never worse
/// than the start there; with validation_reruns, the best mean over the validation streams,
/// never worse than the start's. Deterministic for any thread count; throws stablerl::Error naming
/// the setting for a bad config.
PolicySearchResult search_quadratic(const Model& model, const QuadraticValue& start,
                                    const PolicySearchConfig& config,
                                    std::shared_ptr<const WorkConservingModel> view = nullptr);

}  // namespace stablerl
