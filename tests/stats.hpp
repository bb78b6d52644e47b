#pragma once
// Tolerances for statistical checks, derived from the variance: a mean of n independent seeds
// is compared with the truth within t standard errors, t the Student quantile for n - 1 degrees
// of freedom at a family-wise error of `alpha` over `cells` simultaneous checks (Bonferroni).

#include <cstddef>

#include "stablerl/eval/stability.hpp"

namespace stablerl::testing {

inline double t_multiplier(std::size_t n, std::size_t cells = 1, double alpha = 0.01) {
  return student_t_quantile(1 - alpha / (2 * static_cast<double>(cells)),
                            static_cast<double>(n) - 1);
}

}  // namespace stablerl::testing
