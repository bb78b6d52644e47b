#pragma once
// The check every override of Model::sample_value_sums owes: its sums are those of Model's
// default (the drawn states, valued by max_rewards) bit for bit, from the same uniforms.

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl::test_support {

/// One call of m.sample_value_sums (with `memo`, which may be null) against
/// reference.Model::sample_value_sums without one, both from copies of `rng`: fails (fatally)
/// unless the two sums agree bit for bit and the two streams stand at the same output after.
/// `reference` is m itself unless a test needs Model's default over another model's view of it.
/// Returns the sums in *got. Call it inside ASSERT_NO_FATAL_FAILURE, with a SCOPED_TRACE naming
/// the case.
inline void expect_value_sums_as_drawn(const Model& m, const Model& reference, State s,
                                       std::size_t a, std::size_t n, bool one_uniform,
                                       const Rng& rng, ValueMemo* memo, SampleSums* got = nullptr) {
  std::vector<double> next(n * m.dim()), rewards(n);
  Transitions scratch_fast, scratch_default;
  Rng fast = rng, slow = rng;
  const SampleSums sums = m.sample_value_sums(
      s, a, n, fast, one_uniform, SampleWork{next.data(), rewards.data(), &scratch_fast, memo});
  const SampleSums want = reference.Model::sample_value_sums(
      s, a, n, slow, one_uniform, SampleWork{next.data(), rewards.data(), &scratch_default});
  ASSERT_EQ(std::memcmp(&sums.value, &want.value, sizeof(double)), 0)
      << "action " << a << ", one_uniform " << one_uniform << ", memo " << (memo != nullptr)
      << ": values " << sums.value << " against " << want.value;
  ASSERT_EQ(std::memcmp(&sums.reward, &want.reward, sizeof(double)), 0)
      << "rewards " << sums.reward << " against " << want.reward;
  ASSERT_EQ(fast.next_u64(), slow.next_u64()) << "the same uniforms consumed";
  if (got) *got = sums;
}

}  // namespace stablerl::test_support
