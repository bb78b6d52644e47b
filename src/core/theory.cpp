#include "stablerl/core/theory.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"

namespace stablerl::theory {
namespace {

void check_gamma(double gamma) {
  require_in("gamma", gamma, 0.0, 1.0, true, true);
}
void check_delta(double delta) {
  require_in("delta", delta, 0.0, 1.0, true, true);
}
void check_actions(std::int64_t a) {
  if (a < 1) throw Error("actions", std::to_string(a), "an integer >= 1");
}
void check_positive(const char* field, double x) {
  require_in(field, x, 0.0, INFINITY, true, true);
}

}  // namespace

double v_max(double r_max, double gamma) {
  check_gamma(gamma);
  check_positive("rmax", r_max);
  return r_max / (1.0 - gamma);
}

std::int64_t lemma1_horizon(double gamma, double delta) {
  check_gamma(gamma);
  check_delta(delta);
  double ratio = std::log(delta) / std::log(gamma);
  double nearest = std::round(ratio);
  if (std::fabs(ratio - nearest) <= 1e-12 * std::max(1.0, nearest)) ratio = nearest;
  return static_cast<std::int64_t>(std::ceil(ratio));
}

double lemma1_width(double gamma, double delta, std::int64_t num_actions) {
  check_actions(num_actions);
  double h = static_cast<double>(lemma1_horizon(gamma, delta));
  double base = gamma * gamma / (delta * delta * (1.0 - gamma) * (1.0 - gamma));
  double inner =
      2.0 * h * std::log(2.0 * base * static_cast<double>(num_actions) * h) + std::log(2.0 / delta);
  return 2.0 * base * inner;
}

double vanilla_log10_samples(double num_actions, double width, std::int64_t levels) {
  if (!(num_actions >= 1)) throw Error("actions", format_double(num_actions), "a number >= 1");
  if (!(width >= 1) || !std::isfinite(width)) throw Error("C", format_double(width), "C >= 1");
  if (levels < 0) throw Error("H", std::to_string(levels), "H >= 1");
  if (levels == 0) return -INFINITY;  // nothing drawn: log10(0)
  double x = num_actions * width;
  if (x == 1.0) return std::log10(static_cast<double>(levels));
  // sum_{h=1}^{L} x^h = x (x^L - 1) / (x - 1), evaluated in logs so that it never overflows.
  double lx = std::log10(x);
  double l = static_cast<double>(levels);
  double tail = std::log1p(-std::pow(x, -l)) / std::log(10.0);  // log10(1 - x^-L)
  return lx + l * lx + tail - std::log10(x - 1.0);
}

double vanilla_samples(double num_actions, double width, std::int64_t levels) {
  double l = vanilla_log10_samples(num_actions, width, levels);
  if (levels == 0) return 0.0;
  if (l > 300) return INFINITY;
  double x = num_actions * width, term = 1, total = 0;
  for (std::int64_t h = 1; h <= levels; ++h) {
    term *= x;
    total += term;
  }
  return total;
}

TauAlpha tau_alpha(double alpha, double nu, double gamma, double r_max, std::int64_t num_actions,
                   double gap) {
  check_positive("alpha", alpha);
  check_positive("nu", nu);
  check_gamma(gamma);
  check_positive("rmax", r_max);
  check_actions(num_actions);
  check_positive("gap", gap);
  if (alpha > nu) {
    // |L(s') - L(s)| <= nu forces the drift to satisfy alpha <= nu (Condition 2).
    throw Error(
        "alpha", format_double(alpha),
        "alpha <= nu (the drift cannot exceed the increment bound nu = " + format_double(nu) + ")");
  }
  double a = static_cast<double>(num_actions);
  TauAlpha t{};
  t.drift_term = std::sqrt(alpha / (24.0 * nu));
  t.reward_term = (1.0 - gamma) / (8.0 * r_max);
  t.mixed_term = (1.0 - gamma) * alpha / (48.0 * r_max * a * a * nu);
  t.gap_term = gap / std::log(24.0 * nu * a / alpha);  // the log is >= ln 24 since alpha <= nu
  t.tau = std::min({t.drift_term, t.reward_term, t.mixed_term, t.gap_term});
  return t;
}

double lemma2_eps(double delta, double v_max, double gamma, double zeta, std::int64_t dim) {
  check_delta(delta);
  check_positive("v_max", v_max);
  check_gamma(gamma);
  check_positive("zeta", zeta);
  if (dim < 1) throw Error("dim", std::to_string(dim), "an integer >= 1");
  return delta * v_max * (1.0 - gamma) / (2.0 * zeta * gamma * std::sqrt(static_cast<double>(dim)));
}

double lemma2_log10_grid_states(std::int64_t horizon, double nu_prime, double eps,
                                std::int64_t dim) {
  if (horizon < 1) throw Error("H", std::to_string(horizon), "an integer >= 1");
  check_positive("nu-prime", nu_prime);
  check_positive("eps", eps);
  if (dim < 1) throw Error("dim", std::to_string(dim), "an integer >= 1");
  return static_cast<double>(dim) * std::log10(static_cast<double>(horizon) * nu_prime / eps);
}

double lemma2_width(double gamma, double delta, std::int64_t num_actions,
                    double log10_grid_states) {
  check_gamma(gamma);
  check_delta(delta);
  check_actions(num_actions);
  double base = 8.0 * gamma * gamma / (delta * delta * (1.0 - gamma) * (1.0 - gamma));
  // ln(2 |A| N / delta) with N = 10^log10_grid_states, without forming N.
  double log_term =
      std::log(2.0 * static_cast<double>(num_actions) / delta) + log10_grid_states * std::log(10.0);
  return base * log_term;
}

double lemma2_log10_samples(double width, std::int64_t num_actions, double log10_grid_states) {
  check_actions(num_actions);
  check_positive("C", width);
  return std::log10(width) + std::log10(static_cast<double>(num_actions)) + log10_grid_states;
}

Lemma1 lemma1(double gamma, double delta, std::int64_t num_actions, double r_max) {
  Lemma1 l;
  l.gamma = gamma;
  l.delta = delta;
  l.actions = num_actions;
  l.horizon = lemma1_horizon(gamma, delta);
  l.width = lemma1_width(gamma, delta, num_actions);
  l.log10_samples =
      vanilla_log10_samples(static_cast<double>(num_actions), std::ceil(l.width), l.horizon);
  const bool bounded = std::isfinite(r_max);
  l.v_max = bounded ? v_max(r_max, gamma) : NAN;
  l.error_bound = bounded ? 2 * l.v_max * delta : NAN;
  return l;
}

Lemma2 lemma2(const Lemma1& l1, double zeta, double nu_prime, std::int64_t dim) {
  Lemma2 l;
  l.eps = lemma2_eps(l1.delta, l1.v_max, l1.gamma, zeta, dim);
  l.log10_grid_states = lemma2_log10_grid_states(l1.horizon, nu_prime, l.eps, dim);
  l.width = lemma2_width(l1.gamma, l1.delta, l1.actions, l.log10_grid_states);
  l.log10_samples = lemma2_log10_samples(std::ceil(l.width), l1.actions, l.log10_grid_states);
  return l;
}

}  // namespace stablerl::theory
