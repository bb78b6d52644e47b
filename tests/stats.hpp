#pragma once
// Tolerances for statistical checks, derived from the variance: a mean of n independent seeds
// is compared with the truth within t standard errors, t the Student quantile for n - 1 degrees
// of freedom at a family-wise error of `alpha` over `cells` simultaneous checks (Bonferroni).

#include <cmath>
#include <cstddef>

#include "stablerl/eval/stability.hpp"

namespace stablerl::testing {

inline double t_multiplier(std::size_t n, std::size_t cells = 1, double alpha = 0.01) {
  return student_t_quantile(1 - alpha / (2 * static_cast<double>(cells)),
                            static_cast<double>(n) - 1);
}

/// The upper `alpha` quantile of the chi-square law with df degrees of freedom, by the
/// Wilson-Hilferty cube-root normal approximation (within 1% of the exact quantile for df >= 5
/// at alpha = 1e-3, and above it there, so a bound from it is slightly lenient, never tighter).
inline double chi_square_upper(double df, double alpha = 1e-3) {
  const double z = student_t_quantile(1 - alpha, 1e9);  // the normal quantile
  const double c = 2 / (9 * df), x = 1 - c + z * std::sqrt(c);
  return df * x * x * x;
}

}  // namespace stablerl::testing
