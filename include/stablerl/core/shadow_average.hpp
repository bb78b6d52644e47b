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
/// run to 300 jobs once in 10^5 steps then scores as if it never did).
class ShadowAverage {
 public:
  /// For a path of `steps` steps from states of dimension d: the features are the monomials of
  /// degree 1 to 3 while d <= 6 (83 of them at d = 6), 1 and 2 while d <= 12, s_i and s_i^2
  /// above (the covariance costs features^2 / 2 per fitted step).
  ShadowAverage(std::size_t d, std::uint64_t steps);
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

 private:
  struct Half {
    std::uint64_t n = 0, n_fit = 0;
    double sum_r = 0, fit_r = 0;
    std::vector<double> sum_z;                  // every step
    std::vector<double> fit_z, fit_zr, fit_zz;  // every kFitStride-th; fit_zz lower triangle
  };
  void features(const double* s, double* out) const;
  // beta fitted on h's steps, or empty where it has too few.
  std::vector<double> fit(const Half& h) const;

  static constexpr std::uint64_t kFitStride = 8;
  std::size_t d_, degree_, m_;
  std::uint64_t half_steps_, n_ = 0;
  Half half_[2];
  std::vector<double> phi_s_, phi_next_, z_;
};

}  // namespace stablerl
