#pragma once
// Internal: Anderson acceleration (type II, Walker and Ni 2011) of a fixed-point iteration
// x <- F(x) on long vectors. The average-reward sweeps converge at the rate of the chain's
// slowest mode, thousands of sweeps for a heavily loaded network; mixing the last m iterates to
// cancel that mode cuts the sweeps by an order of magnitude. It changes only how fast the
// iterates approach a solution, never what is certified: the gain bounds are computed from the
// final h whatever produced it.

#include <cstddef>
#include <vector>

namespace stablerl::detail {

class Anderson {
 public:
  /// n: the vector length; depth: how many past differences are mixed (0 turns it off).
  Anderson(std::size_t n, std::size_t depth);

  /// Given the iterate x and its image g = F(x), replaces x with the next iterate: the
  /// combination of past images whose residuals F(x) - x have the smallest 2-norm. Returns the
  /// 2-norm of this step's residual g - x.
  double step(std::vector<double>& x, const std::vector<double>& g);

  /// Forgets the history (after a step that made the residual much worse).
  void restart() { stored_ = 0, have_last_ = false; }

 private:
  std::size_t n_, depth_, stored_ = 0, next_ = 0;
  bool have_last_ = false;
  std::vector<double> last_f_, last_g_;  // the previous residual and image
  std::vector<std::vector<double>> df_, dg_;
  std::vector<double> gram_;  // df_i . df_j, depth x depth
};

/// Sum of a[i] * b[i] in a fixed order of fixed chunks: the same for any number of threads.
double dot(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace stablerl::detail
