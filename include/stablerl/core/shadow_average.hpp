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

#include <cstddef>
#include <cstdint>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

/// Accumulates (r_t, Z_t) step by step; estimate() is the controlled mean. beta is cross-fitted
/// over the two halves of the path (each half's Z weighted by the beta fitted on the other): a
/// beta fitted on the steps it controls would also fit away their noise, and along a path with
/// one long excursion it explains most of the excursion's cost away (a policy that lets a queue
/// run to 300 jobs once in 10^5 steps then scores as if it never did). And a fit read far beyond
/// the states it was made on can be arbitrarily off: on dg_reentrant_6 a policy that changes
/// past ||s||_1 = 126 reached it in one half of a path and not in the other, and the cubic fitted
/// on the other half gave a controlled mean of +71 (a chain with only costs; its plain mean
/// -14.4). So g is read within twice the range (the largest |s_i|, coordinate by coordinate)
/// that the half it was fitted on saw: the second half's states are clipped there, so that g is
/// flat beyond it and such steps count at their plain reward; the first half, whose sums are made
/// before the second half's range is known, counts at its plain rewards as a whole where it went
/// beyond twice that range. Any clipped g leaves the estimate consistent (its Z still
/// telescopes), and a path that stays within twice each other half's range is estimated as
/// without the clip.
class ShadowAverage {
 public:
  /// For a path of `steps` steps from states of dimension d: the features are the monomials of
  /// degree 1 to 3 while d <= 6 (83 of them at d = 6), 1 and 2 while d <= 12, s_i and s_i^2
  /// above (the covariance costs features^2 / 2 per fitted step). `clip = false` reads each
  /// fit as it is everywhere (the estimator before the guard, which policy search keeps).
  ShadowAverage(std::size_t d, std::uint64_t steps, bool clip = true);
  /// One step from s: its reward and the explicit distribution of the next state (entries equal
  /// to s add nothing to Z and are skipped).
  void add(State s, double reward, const Transitions& next);
  /// The mean reward with the cross-fitted control variates: the plain mean until each half's
  /// fit has more than twice as many steps as features (so also where fewer than steps / 2
  /// were added: the second half is empty); a Z_k that never varied gets weight 0.
  double estimate() const;
  /// The plain mean of the rewards.
  double plain_mean() const;
  std::size_t steps() const { return static_cast<std::size_t>(n_); }
  std::size_t num_features() const { return m_; }
  /// Steps that count at their plain reward or nearly: those of the second half at which the
  /// state or one of its next states lay beyond twice the first half's range (g read clipped),
  /// and the whole first half where it went beyond twice the second half's range.
  std::size_t clipped_steps() const;

 private:
  struct Half {
    std::uint64_t n = 0, n_fit = 0;
    double sum_r = 0, fit_r = 0;
    std::vector<double> sum_z;                  // every step
    std::vector<double> fit_z, fit_zr, fit_zz;  // every kFitStride-th; fit_zz lower triangle
    std::vector<double> seen;                   // max |s_i| over its states and next states
  };
  void features(const double* s, double* out) const;
  // Z of one step into z, from the states as they are (cap null) or clipped to [-cap, cap].
  void step_z(State s, const Transitions& next, const double* cap, double* z);
  bool first_half_beyond() const;
  // beta fitted on h's steps, or empty where it has too few.
  std::vector<double> fit(const Half& h) const;

  static constexpr std::uint64_t kFitStride = 8;
  static constexpr double kClipMargin = 2;
  std::size_t d_, degree_, m_;
  std::uint64_t half_steps_, n_ = 0, clipped_ = 0;
  bool clip_;
  Half half_[2];
  std::vector<double> cap_;  // the second half's clip: twice the first half's range
  std::vector<double> phi_s_, phi_next_, x_, z_, z_clipped_;
};

}  // namespace stablerl
