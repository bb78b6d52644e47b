#include "careful_kernel.hpp"

#include <algorithm>
#include <string>

#include "stablerl/core/error.hpp"

namespace stablerl::bench {

namespace {

// 1 when the output's 53 bits fall below the threshold: Rng::bernoulli_below without a branch.
int below(std::uint64_t bits, std::uint64_t threshold) {
  return static_cast<int>((bits >> 11) < threshold);
}

// A tree size, checked before any table is sized by it.
std::size_t at_least_one(const char* field, int v) {
  if (v < 1) throw Error(field, std::to_string(v), "an integer >= 1");
  return static_cast<std::size_t>(v);
}

double reward(int q0, int q1) {
  // stablerl's weighted sum 0 + 1 q0 + 1 q1 is the integer sum, exact in a double.
  return 1.0 / (1.0 + static_cast<double>(q0 + q1));
}

}  // namespace

CarefulSparseSampling::CarefulSparseSampling(int width, int depth, double gamma,
                                             std::array<double, 2> lambda, std::array<double, 2> mu)
    : width_(at_least_one("C", width)),
      depth_(at_least_one("H", depth)),
      gamma_(gamma),
      lambda_bits_{bernoulli_threshold(lambda[0]), bernoulli_threshold(lambda[1])},
      mu_bits_{bernoulli_threshold(mu[0]), bernoulli_threshold(mu[1])},
      children_(depth_ * width_),
      q_(depth_) {}

std::array<double, 2> CarefulSparseSampling::q(std::array<int, 2> root, Rng& rng) {
  std::array<double, 2> out{};
  q_values(root[0], root[1], 0, rng, out.data());
  return out;
}

void CarefulSparseSampling::q_values(int q0, int q1, std::size_t level, Rng& rng, double* out) {
  const double r = reward(q0, q1);
  if (level + 1 == depth_) {
    out[0] = out[1] = r;  // V^H = 0: the last level's draws are skipped
    return;
  }
  const double inv_c = 1.0 / static_cast<double>(width_);
  const bool above_last = level + 2 == depth_;
  std::array<int, 2>* kids = children_.data() + level * width_;
  for (int a = 0; a < 2; ++a) {
    // The C children first (the stream's order: per sample the service, then each arrival).
    const int busy = a == 0 ? static_cast<int>(q0 > 0) : static_cast<int>(q1 > 0);
    RngBlock<3> g(rng);
    for (std::size_t i = 0; i < width_; ++i) {
      const std::array<std::uint64_t, 3> bits = g.next();
      const int done = below(bits[0], mu_bits_[a]) & busy;
      kids[i] = {q0 - (a == 0 ? done : 0) + below(bits[1], lambda_bits_[0]),
                 q1 - (a == 1 ? done : 0) + below(bits[2], lambda_bits_[1])};
    }
    g.store(rng);
    samples_ += width_;
    double reward_sum = 0, value_sum = 0;
    for (std::size_t i = 0; i < width_; ++i) reward_sum += r;
    if (above_last) {
      for (std::size_t i = 0; i < width_; ++i) value_sum += reward(kids[i][0], kids[i][1]);
    } else {
      double* q = q_[level + 1].data();
      for (std::size_t i = 0; i < width_; ++i) {
        q_values(kids[i][0], kids[i][1], level + 1, rng, q);
        value_sum += std::max(q[0], q[1]);
      }
    }
    out[a] = reward_sum * inv_c + gamma_ * value_sum * inv_c;
  }
}

}  // namespace stablerl::bench
