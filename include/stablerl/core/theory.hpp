#pragma once
// The paper's parameter formulas ("Stable Reinforcement Learning with Unbounded State Space",
// Shah, Xie, Xu). Each function cites the equation it implements; logarithms are natural. Every
// function validates its arguments and throws stablerl::Error naming the offending one.

#include <cstdint>

namespace stablerl::theory {

/// V_max = R_max / (1 - gamma): the range of V and Q for rewards in [0, R_max] (Section 2.1).
double v_max(double r_max, double gamma);

/// Lemma 1 (eq. spare_oracle_C): H = ceil(log_gamma delta). A ratio within 1e-12 of an integer
/// counts as that integer, so that e.g. gamma = 0.5, delta = 0.25 gives 2, not 3.
std::int64_t lemma1_horizon(double gamma, double delta);

/// Lemma 1 (eq. spare_oracle_C): C = 2 gamma^2 / (delta^2 (1-gamma)^2) *
///   (2 H ln(2 gamma^2 |A| H / (delta^2 (1-gamma)^2)) + ln(2 / delta)), with H from
/// lemma1_horizon. Real-valued; a run uses ceil(C).
double lemma1_width(double gamma, double delta, std::int64_t num_actions);

/// log10 of the number of generative-model samples the vanilla oracle draws:
/// sum_{h=1}^{levels} (|A| C)^h (Lemma 1: O((|A| C)^H)). levels = H is the paper's count;
/// levels = H - 1 is what the oracle draws when it skips the unused leaf level.
double vanilla_log10_samples(double num_actions, double width, std::int64_t levels);

/// The same count as a number: exact (summed term by term) below 2^53, +inf past 1e300.
double vanilla_samples(double num_actions, double width, std::int64_t levels);

/// The four terms whose minimum is Theorem 1's tau(alpha) (eq. cond:tau).
struct TauAlpha {
  double drift_term;                          ///< sqrt(alpha / (24 nu))
  double reward_term;                         ///< (1 - gamma) / (8 R_max)
  double mixed_term;                          ///< (1 - gamma) alpha / (48 R_max |A|^2 nu)
  double gap_term;                            ///< Delta_min / ln(24 nu |A| / alpha)
  double tau;                                 ///< the minimum of the four
  double delta() const { return tau * tau; }  ///< Theorem 1's delta = tau^2
};

/// Theorem 1 (eq. cond:tau). alpha: drift of the Lyapunov function under the optimal policy;
/// nu: its increment bound (alpha <= nu necessarily); r_max: reward range; gap: Delta_min.
TauAlpha tau_alpha(double alpha, double nu, double gamma, double r_max, std::int64_t num_actions,
                   double gap);

/// Lemma 2: the grid spacing eps = delta V_max (1 - gamma) / (2 zeta gamma sqrt(d)), with zeta
/// the Lipschitz constant of V* (Condition 3) and d the state dimension.
double lemma2_eps(double delta, double v_max, double gamma, double zeta, std::int64_t dim);

/// Lemma 2's proof: N(H, eps) = (H nu' / eps)^d grid states within H steps of the root (nu'
/// bounds ||s' - s||). Returned as log10, since it overflows quickly.
double lemma2_log10_grid_states(std::int64_t horizon, double nu_prime, double eps,
                                std::int64_t dim);

/// Lemma 2's proof, the C its choice of lambda gives (from eq. mc2.1):
/// C = 8 gamma^2 / (delta^2 (1-gamma)^2) * ln(2 |A| N(H, eps) / delta), N given as log10.
double lemma2_width(double gamma, double delta, std::int64_t num_actions, double log10_grid_states);

/// log10 of Lemma 2's sample count C |A| N(H, eps).
double lemma2_log10_samples(double width, std::int64_t num_actions, double log10_grid_states);

/// Lemma 1's figures for one (gamma, delta, |A|): what `stablerl theory`, summaries and the
/// adaptive schedule all read, computed in one place.
struct Lemma1 {
  double gamma = 0, delta = 0;
  std::int64_t actions = 0;
  std::int64_t horizon = 0;  ///< H = ceil(log_gamma delta)
  double width = 0;          ///< C, real-valued (a run uses ceil)
  double log10_samples = 0;  ///< log10 sum_{h=1}^{H} (|A| ceil(C))^h
  double v_max = 0;          ///< R_max / (1 - gamma); NaN when the reward is unbounded
  double error_bound = 0;    ///< 2 V_max delta, holding w.p. >= 1 - delta; NaN if unbounded
};
/// r_max: the reward range, or +inf / NaN for an unbounded reward (V_max is then NaN).
Lemma1 lemma1(double gamma, double delta, std::int64_t num_actions, double r_max);

/// Lemma 2's figures for the grid oracle.
struct Lemma2 {
  double eps = 0;                ///< grid spacing
  double log10_grid_states = 0;  ///< log10 N(H, eps)
  double width = 0;              ///< C, real-valued
  double log10_samples = 0;      ///< log10 C |A| N(H, eps)
};
/// zeta: Lipschitz constant of V*; nu_prime: bound on ||s' - s||; dim: state dimension.
Lemma2 lemma2(const Lemma1& l1, double zeta, double nu_prime, std::int64_t dim);

}  // namespace stablerl::theory
