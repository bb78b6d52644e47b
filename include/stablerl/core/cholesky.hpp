#pragma once
// The Cholesky factor of a small dense covariance (policy-search's Gaussian).

#include <cstddef>
#include <vector>

namespace stablerl {

/// Writes into l (n x n, row major, resized) the lower-triangular L with L L^T = a for a
/// symmetric positive semi-definite a (row major; only its lower triangle is read). A pivot
/// that is not above n x 2^-52 x a_kk (zero or negative by rounding) or not finite (an
/// overflowed variance, NaN) gets a zero column, so a degenerate direction is left unexplored
/// instead of inflated by round-off or filled with infinities.
void cholesky_lower(const std::vector<double>& a, std::size_t n, std::vector<double>& l);

}  // namespace stablerl
