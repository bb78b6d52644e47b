#pragma once
// Drawing one outcome of a finite distribution from one uniform, by its inverse CDF: what the
// outcome-count paths and Model::sample_one_uniform share.

#include <algorithm>
#include <cstddef>

namespace stablerl {

/// The outcome a uniform u in [0, 1) picks from the running sums cum[0, bounds) of a
/// distribution's probabilities (bounds = the index of its last outcome of positive mass): the
/// number of sums at or below u, so a u above the last sum (rounding) goes to that last
/// outcome. Counted without a branch up to 16 sums (the outcome of a uniform is unpredictable,
/// and a mispredicted branch per draw cost more than the draw), by binary search above.
inline std::size_t inverse_cdf_pick(double u, const double* cum, std::size_t bounds) {
  if (bounds > 16) return static_cast<std::size_t>(std::upper_bound(cum, cum + bounds, u) - cum);
  std::size_t j = 0;
  for (std::size_t k = 0; k < bounds; ++k) j += static_cast<std::size_t>(u >= cum[k]);
  return j;
}

}  // namespace stablerl
