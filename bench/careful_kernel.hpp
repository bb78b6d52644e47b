#pragma once
// A careful hand-written vanilla sparse-sampling kernel for two_queue: the same algorithm and
// the same use of the stream as stablerl's oracle with the model's own draws (three pcg64
// outputs per sample, drawn as RngBlock<3> draws them; the Bernoulli thresholds of
// bernoulli_threshold; the same sums in the same order), written the way one would write it
// for this one model: integer queue lengths on a fixed stack of arrays, the reward formed with
// the sample, no virtual call, no model or oracle object. Its Q values are stablerl's bit for
// bit (tests/cli/test_bench.cpp), so `stablerl bench` can time the two in the same rounds and
// report what the library's generality costs.

#include <array>
#include <cstdint>
#include <vector>

#include "stablerl/core/rng.hpp"

namespace stablerl::bench {

/// Vanilla sparse sampling on two_queue (service first, no buffer, reward 1 / (1 + q1 + q2)),
/// V^H = 0 with the last level's draws skipped, as SparseSamplingOracle does by default.
class CarefulSparseSampling {
 public:
  CarefulSparseSampling(int width, int depth, double gamma,
                        std::array<double, 2> lambda = {0.3, 0.3},
                        std::array<double, 2> mu = {0.9, 0.9});
  /// Q^0(root, a) for a = serve1, serve2, every sample drawn from rng.
  std::array<double, 2> q(std::array<int, 2> root, Rng& rng);
  /// Samples drawn since construction.
  std::uint64_t samples() const { return samples_; }

 private:
  // Q^level(x, .) into out; draws from rng.
  void q_values(int q0, int q1, std::size_t level, Rng& rng, double* out);

  std::size_t width_, depth_;
  double gamma_;
  std::array<std::uint64_t, 2> lambda_bits_, mu_bits_;
  std::vector<std::array<int, 2>> children_;  // per level, C children
  std::vector<std::array<double, 2>> q_;      // per level, the Q values of a child
  std::uint64_t samples_ = 0;
};

}  // namespace stablerl::bench
