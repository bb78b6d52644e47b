// Anderson acceleration with a ring of past differences and an incrementally kept Gram matrix.

#include "anderson.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace stablerl::detail {
namespace {

constexpr std::size_t kChunk = std::size_t{1} << 15;

// Solves the small system a x = b (row-major n x n) by Gaussian elimination with partial
// pivoting; a and b are overwritten. A pivot that vanishes leaves that unknown at 0.
std::vector<double> solve_small(std::vector<double> a, std::vector<double> b) {
  const std::size_t n = b.size();
  for (std::size_t c = 0; c < n; ++c) {
    std::size_t p = c;
    for (std::size_t r = c + 1; r < n; ++r) {
      if (std::fabs(a[r * n + c]) > std::fabs(a[p * n + c])) p = r;
    }
    if (a[p * n + c] == 0) continue;
    for (std::size_t k = 0; k < n; ++k) std::swap(a[c * n + k], a[p * n + k]);
    std::swap(b[c], b[p]);
    for (std::size_t r = c + 1; r < n; ++r) {
      const double f = a[r * n + c] / a[c * n + c];
      for (std::size_t k = c; k < n; ++k) a[r * n + k] -= f * a[c * n + k];
      b[r] -= f * b[c];
    }
  }
  std::vector<double> x(n, 0.0);
  for (std::size_t c = n; c-- > 0;) {
    if (a[c * n + c] == 0) continue;
    double s = b[c];
    for (std::size_t k = c + 1; k < n; ++k) s -= a[c * n + k] * x[k];
    x[c] = s / a[c * n + c];
  }
  return x;
}

}  // namespace

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  const std::size_t n = a.size(), chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> part(chunks, 0.0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1), [&](const auto& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      double s = 0;
      const std::size_t end = std::min(n, (c + 1) * kChunk);
      for (std::size_t i = c * kChunk; i < end; ++i) s += a[i] * b[i];
      part[c] = s;
    }
  });
  double s = 0;
  for (double p : part) s += p;
  return s;
}

Anderson::Anderson(std::size_t n, std::size_t depth)
    : n_(n), depth_(depth), df_(depth), dg_(depth), gram_(depth * depth, 0.0) {}

double Anderson::step(std::vector<double>& x, const std::vector<double>& g) {
  std::vector<double> f(n_);
  for (std::size_t i = 0; i < n_; ++i) f[i] = g[i] - x[i];
  const double norm = std::sqrt(dot(f, f));
  if (depth_ == 0) {
    x = g;
    return norm;
  }
  if (have_last_) {
    const std::size_t slot = next_;
    df_[slot].resize(n_);
    dg_[slot].resize(n_);
    for (std::size_t i = 0; i < n_; ++i) {
      df_[slot][i] = f[i] - last_f_[i];
      dg_[slot][i] = g[i] - last_g_[i];
    }
    stored_ = std::min(stored_ + 1, depth_);
    next_ = (next_ + 1) % depth_;
    for (std::size_t j = 0; j < stored_; ++j) {
      const double v = dot(df_[slot], df_[j]);
      gram_[slot * depth_ + j] = v;
      gram_[j * depth_ + slot] = v;
    }
  }
  last_f_ = f;
  last_g_ = g;
  have_last_ = true;
  if (stored_ == 0) {
    x = g;
    return norm;
  }
  // min || f - DF gamma ||: (DF^T DF + reg I) gamma = DF^T f, with a small ridge against
  // nearly dependent differences.
  const std::size_t m = stored_;
  std::vector<double> a(m * m), b(m);
  double scale = 0;
  for (std::size_t i = 0; i < m; ++i) scale = std::max(scale, gram_[i * depth_ + i]);
  for (std::size_t i = 0; i < m; ++i) {
    for (std::size_t j = 0; j < m; ++j) a[i * m + j] = gram_[i * depth_ + j];
    a[i * m + i] += 1e-10 * scale;
    b[i] = dot(df_[i], f);
  }
  const std::vector<double> gamma = solve_small(std::move(a), std::move(b));
  x = g;
  for (std::size_t j = 0; j < m; ++j) {
    const double c = gamma[j];
    const std::vector<double>& d = dg_[j];
    for (std::size_t i = 0; i < n_; ++i) x[i] -= c * d[i];
  }
  return norm;
}

}  // namespace stablerl::detail
