#pragma once
// The average reward of a simulated path with shadow functions as control variates
// (Henderson, Meyn and Tadic 2003, "Performance evaluation and policy selection in multiclass
// networks"): for any g, Z_t = E[g(s_{t+1}) | s_t, a_t] - g(s_t) has mean zero along the path
// (its sum telescopes to g(s_T) - g(s_0) less a martingale), so the mean of r_t - beta . Z_t
// estimates the same average reward as the mean of r_t. With g = beta . phi near the policy's
// relative value function (Poisson's equation: r + Pg - g = the average) the residual is
// nearly constant and its mean has a fraction of the plain mean's variance; where the relative
// value is in the span of phi (a birth-death queue: a quadratic), it is exact. phi are the
// monomials of the state up to degree 3 (the relative values of queueing networks grow
// quadratically, and bend between the regions where a policy acts differently), fewer in high
// dimension; beta is a least-squares fit on the path, cross-fitted (below), which biases the
// estimate by O(1 / T) only.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

/// Accumulates (r_t, Z_t) step by step; estimate() is the controlled mean. A beta fitted on the
/// steps it controls would also fit away their noise: along a path with one long excursion it
/// explains most of the excursion's cost away (a policy that lets a queue run to 300 jobs once in
/// 10^5 steps then scores as if it never did). So each step is weighted by a fit made without
/// it, in one of two ways.
/// - clip = true (runs' --control-variates): forward. Past the first t_1 = max(steps / 8,
///   8 max(16 m, 512)) steps the path falls into blocks [t_k, 2 t_k), each weighted by the fit
///   on every step before it, with g read at the state clipped, coordinate by coordinate, to twice
///   the largest |s_i| that fit saw. A cubic read far beyond the states it was fitted on can be
///   arbitrarily off: on dg_reentrant_6 a policy that changes past ||s||_1 = 126 got a
///   controlled mean of +71 (a chain with only costs; plain -14.4) from the two halves below.
///   Where g is clipped it is flat, so a step beyond twice the range counts at its plain
///   reward. The fit and the clip are fixed before a block's first step, so any such g leaves
///   the estimate consistent (its Z telescopes within each block). The steps before t_1 take
///   the fit of the whole path, of which they are an eighth (more on a path shorter than
///   64 max(16 m, 512) steps; fits on the first few thousand
///   steps alone gave it 5 times the standard error on criss_cross_ih, 0.0031 against 0.00063); a
///   path whose relative value is in the span stays exact wherever it stays within twice the range
///   each block's fit saw.
/// - clip = false (policy search's scores): the two halves of the path, each weighted by the
///   fit on the other, read as fitted everywhere.
/// Forward, each block (and the first part) is also cut into 16 batches, and where the
/// controlled batch means vary more than the plain ones and those of the control beta . Z more
/// than the rewards', the fit is adding noise, not taking it out, and the block is read at its
/// plain rewards. A weighting fixed before the block leaves the estimate unbiased however wild
/// the fit, but not its noise: on dg_reentrant_6 a block fitted on the 450,000 steps before it
/// (its largest weight 1.2e3 against about 250 in every other block) moved its 450,000 steps by
/// +10.4 per step, and a replication read -11.52 against -13.69 to -13.89 for the other three
/// of the same policy (-14.11 with the rule). Choosing by the batch means selects on the
/// block's own noise, a second-order effect next to that. (The halves, the search's scores,
/// keep no such rule: with it, a half whose fit adds noise failing its candidate, the default
/// planner on dg_reentrant_6 cost 13.883 on average over training seeds 1 to 8 against 13.865
/// without, README.)
class ShadowAverage {
 public:
  /// For a path of `steps` steps from states of dimension d (it sets the halves and the first
  /// forward block; more steps may be added): the features are the monomials of degree 1 to 3 while
  /// d <= 6 (83 of them at d = 6), 1 and 2 while d <= 12, s_i and s_i^2 above (the covariance costs
  /// features^2 / 2 per fitted step).
  /// `bounds`: the range of R(s, a) over every state (Model::reward_bounds()).
  ShadowAverage(std::size_t d, std::uint64_t steps, bool clip = true,
                RewardBounds bounds = {-INFINITY, INFINITY});
  /// One step from s: its reward and the explicit distribution of the next state (entries equal
  /// to s add nothing to Z and are skipped).
  void add(State s, double reward, const Transitions& next);
  /// The controlled mean reward. The plain mean where the estimate is not finite or lies
  /// outside `bounds`, the range of R (no average reward can: a fit read far from the states it
  /// was made on, as the halves are, gave a validation run of the search on dg_reentrant_6 a
  /// mean reward of +3.6e9 on a chain with only costs, and the search chose it; the range of
  /// the path's own rewards would be wrong, as the estimate is the long-run average, which a
  /// path from far out never comes near), and: forward,
  /// until the path passes t_1 (before that only the whole path's fit, which includes those
  /// steps, could weigh them); with halves, until each half's fit has more than twice as many
  /// fitted steps as features (so also where fewer than steps / 2 were added). A Z_k that
  /// never varied gets weight 0.
  double estimate() const { return reading().value; }
  /// estimate() (value) and whether it is the plain mean because the fit failed (its controlled
  /// mean not finite or outside `bounds`), as opposed to a controlled mean or a path too short
  /// to fit; forward, also the steps of the blocks (or of the first part) read at their plain
  /// rewards because their fit added noise (above; 0 with halves), counted whether or not the
  /// reading as a whole then falls back to the plain mean.
  struct Reading {
    double value = 0;
    bool failed = false;
    std::uint64_t plain_steps = 0;
  };
  Reading reading() const;
  /// The plain mean of the rewards.
  double plain_mean() const;
  std::size_t steps() const { return static_cast<std::size_t>(n_); }
  std::size_t num_features() const { return m_; }
  /// Forward: the steps past t_1 at which the state or one of the next states listed for it lay
  /// beyond twice the range the block's fit saw, so that g was read clipped there (0 with
  /// halves).
  std::size_t clipped_steps() const { return static_cast<std::size_t>(clipped_); }

 private:
  // The fit's sums over every kFitStride-th step; fit_zz is the lower triangle.
  struct Sums {
    std::uint64_t n_fit = 0;
    double fit_r = 0;
    std::vector<double> fit_z, fit_zr, fit_zz;
    void init(std::size_t m);
    void add(double reward, const std::vector<double>& z);
  };
  // Batch sums of one stretch of the path that one fit weighs: kSegmentBatches batches of `len`
  // steps (the last also takes any steps past them), of the rewards and of either beta . Z
  // (forward blocks, beta known) or the m components of Z (beta fitted later).
  struct Segment {
    std::uint64_t len = 1, n = 0;
    std::vector<double> r, c, z;
    void init(std::uint64_t steps, std::size_t m);  // m = 0: beta . Z kept
    std::size_t batch() const;
  };
  struct Half {
    std::uint64_t n = 0;
    double sum_r = 0;
    std::vector<double> sum_z;  // every step
    Sums fit;
  };
  void features(const double* s, double* out) const;
  // Z of one step into z, from the states as they are (cap null) or clipped to [-cap, cap].
  void step_z(State s, const Transitions& next, const double* cap, double* z);
  void add_halves(State s, double reward, const Transitions& next);
  void add_forward(State s, double reward, const Transitions& next);
  // beta fitted on the sums, or empty where they hold too few steps.
  std::vector<double> fit(const Sums& h) const;

  static constexpr std::uint64_t kFitStride = 8;
  static constexpr std::uint64_t kFitPerFeature = 16, kMinFit = 512;
  static constexpr double kClipMargin = 2;
  // The controlled mean where it is a possible average reward, else the plain mean.
  Reading checked(double controlled) const;
  // Whether the segment's controlled batch means (r less beta . Z, with `beta` where the
  // segment kept Z) vary more than its plain ones, and the control's more than the rewards':
  // the fit then adds noise instead of taking it out. False with fewer than kMinBatches full
  // batches.
  bool noisier_than_plain(const Segment& seg, const std::vector<double>* beta) const;
  struct Forward {
    double value = 0;         // the controlled sum of rewards
    std::uint64_t plain = 0;  // steps of the segments read plain
    bool ok = false;          // false: no fit yet
  };
  Forward forward() const;
  static constexpr std::size_t kSegmentBatches = 16, kMinBatches = 8;
  RewardBounds bounds_;
  std::size_t d_, degree_, m_;
  bool clip_;
  std::uint64_t n_ = 0;
  // clip = false
  std::uint64_t half_steps_;
  Half half_[2];
  // clip = true
  std::uint64_t first_block_, next_block_, clipped_ = 0;
  double sum_r_ = 0, controlled_ = 0;
  Sums all_;                    // every step so far
  std::vector<double> sum_z0_;  // Z summed over the steps before t_1
  // The same steps by batch (first_.z, blocks_[k].c sum to sum_z0_ and controlled_ up to
  // rounding; the running sums are kept so that an estimate the rule leaves alone is the
  // same, bit for bit, as before it).
  Segment first_;                          // the steps before t_1
  std::vector<Segment> blocks_;            // each block past t_1
  std::vector<double> beta_, cap_, seen_;  // the block's fit and its clip; max |s_i| so far
  std::vector<double> phi_s_, phi_next_, x_, z_, z_clipped_;
};

}  // namespace stablerl
