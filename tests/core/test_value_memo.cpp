#include "stablerl/core/value_memo.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

namespace stablerl {
namespace {

// What was claimed is found under its own key only; a later claim of a key that maps to the
// same slot evicts it (found no more, never read as the newcomer's), and -0 is not 0.
TEST(ValueMemo, FindsWhatWasClaimedUnderItsKeyAndNothingElse) {
  ValueMemo memo;
  const std::vector<double> s{5, 3};
  EXPECT_EQ(memo.find(s, 0), nullptr) << "empty";
  double* v = memo.claim(s, 0);
  v[0] = 1.5;
  v[ValueMemo::kMaxValues - 1] = 2.5;
  const double* got = memo.find(s, 0);
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got[0], 1.5);
  EXPECT_EQ(got[ValueMemo::kMaxValues - 1], 2.5);
  EXPECT_EQ(memo.find(s, 1), nullptr) << "another tag";
  EXPECT_EQ(memo.find(std::vector<double>{5, 4}, 0), nullptr) << "another state";
  EXPECT_EQ(memo.find(std::vector<double>{5}, 0), nullptr) << "a prefix of the state";
  EXPECT_EQ(memo.find(std::vector<double>{5, 3, 0}, 0), nullptr) << "a longer state";
  ValueMemo zeros;
  zeros.claim(std::vector<double>{0.0}, 0)[0] = 7;
  EXPECT_EQ(zeros.find(std::vector<double>{-0.0}, 0), nullptr);
  // A state padded with zeros is another state, whichever slot it falls in (found by review:
  // {11, 3, 0} once read {11, 3}'s values).
  ValueMemo lengths;
  lengths.claim(std::vector<double>{11, 3}, 0)[0] = 1;
  EXPECT_EQ(lengths.find(std::vector<double>{11, 3, 0}, 0), nullptr);
  for (double x = 0; x < 64; ++x) {
    lengths.claim(std::vector<double>{x, 0}, 0)[0] = x;
    EXPECT_EQ(lengths.find(std::vector<double>{x}, 0), nullptr) << x;
    EXPECT_EQ(lengths.find(std::vector<double>{x, 0, 0}, 0), nullptr) << x;
  }
  // Past kMaxDim coordinates: never found, and a claim throws before it changes anything.
  const std::vector<double> wide(ValueMemo::kMaxDim + 1, 1.0);
  EXPECT_EQ(lengths.find(wide, 0), nullptr);
  EXPECT_THROW(lengths.claim(wide, 0), std::length_error);
  EXPECT_NE(lengths.find(std::vector<double>{11, 3}, 0), nullptr) << "nothing dropped";
  // Fill far more keys than slots: every key found holds its own values.
  std::size_t found = 0;
  for (int x = 0; x < 40; ++x) {
    for (int y = 0; y < 40; ++y) {
      const std::vector<double> k{static_cast<double>(x), static_cast<double>(y)};
      memo.claim(k, 3)[0] = x * 100.0 + y;
    }
  }
  for (int x = 0; x < 40; ++x) {
    for (int y = 0; y < 40; ++y) {
      const std::vector<double> k{static_cast<double>(x), static_cast<double>(y)};
      if (const double* h = memo.find(k, 3)) {
        ++found;
        ASSERT_EQ(h[0], x * 100.0 + y) << x << ", " << y;
      }
    }
  }
  EXPECT_GT(found, ValueMemo::kSlots / 2) << "the keys spread over the slots";
  EXPECT_LE(found, ValueMemo::kSlots);
}

}  // namespace
}  // namespace stablerl
