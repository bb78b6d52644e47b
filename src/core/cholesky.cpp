#include "stablerl/core/cholesky.hpp"

#include <cmath>
#include <limits>

namespace stablerl {

void cholesky_lower(const std::vector<double>& a, std::size_t n, std::vector<double>& l) {
  l.assign(n * n, 0.0);
  const double eps = static_cast<double>(n) * std::numeric_limits<double>::epsilon();
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t j = 0; j <= k; ++j) {
      double x = a[k * n + j];
      for (std::size_t i = 0; i < j; ++i) x -= l[k * n + i] * l[j * n + i];
      if (j == k) {
        l[k * n + k] = std::isfinite(x) && x > 0 && x > eps * a[k * n + k] ? std::sqrt(x) : 0.0;
      } else {
        l[k * n + j] = l[j * n + j] > 0 ? x / l[j * n + j] : 0.0;
      }
    }
  }
}

}  // namespace stablerl
