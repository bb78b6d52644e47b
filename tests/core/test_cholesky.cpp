#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "stablerl/core/cholesky.hpp"

namespace stablerl {
namespace {

// L L^T of a row-major lower factor.
std::vector<double> times_transpose(const std::vector<double>& l, std::size_t n) {
  std::vector<double> out(n * n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t k = 0; k < n; ++k) out[i * n + j] += l[i * n + k] * l[j * n + k];
    }
  }
  return out;
}

TEST(Cholesky, FactorsAPositiveDefiniteMatrixIntoALowerTriangle) {
  // a = M M^T for a full-rank M, so every pivot is positive.
  const std::size_t n = 4;
  const std::vector<double> m{2, 0, 0, 0, 1, 3, 0, 0, -1, 0.5, 1, 0, 4, -2, 0.25, 0.5};
  std::vector<double> a(n * n, 0.0), l;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t k = 0; k < n; ++k) a[i * n + j] += m[i * n + k] * m[j * n + k];
    }
  }
  cholesky_lower(a, n, l);
  // The factor with a positive diagonal is unique, and m is it.
  for (std::size_t i = 0; i < n * n; ++i) EXPECT_NEAR(l[i], m[i], 1e-12) << i;
  const std::vector<double> back = times_transpose(l, n);
  for (std::size_t i = 0; i < n * n; ++i) EXPECT_NEAR(back[i], a[i], 1e-12) << i;
}

TEST(Cholesky, LeavesTheDegenerateDirectionsOfASingularMatrixUnexplored) {
  // a = v v^T: rank one, so only the first column of L is nonzero, and L L^T is still a.
  const std::size_t n = 3;
  const std::vector<double> v{2, -1, 3};
  std::vector<double> a(n * n), l;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) a[i * n + j] = v[i] * v[j];
  }
  cholesky_lower(a, n, l);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(l[i * n], v[i], 1e-12);
    for (std::size_t j = 1; j < n; ++j) EXPECT_EQ(l[i * n + j], 0.0) << i << "," << j;
  }
  const std::vector<double> back = times_transpose(l, n);
  for (std::size_t i = 0; i < n * n; ++i) EXPECT_NEAR(back[i], a[i], 1e-12) << i;
  // A NaN or infinite variance gives a zero column, not NaN or infinite samples.
  for (double bad : {NAN, INFINITY}) {
    a = {1, 0, 0, bad};
    cholesky_lower(a, 2, l);
    EXPECT_EQ(l, (std::vector<double>{1, 0, 0, 0})) << bad;
  }
}

}  // namespace
}  // namespace stablerl
