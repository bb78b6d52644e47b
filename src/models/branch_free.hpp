#pragma once
// Branch-free 0/1 factors for the models' sample loops, where the outcome a branch would test is
// random: such a branch is mispredicted about as often as the rarer outcome, which cost more per
// sample than the random numbers themselves.

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace stablerl::detail {

// 1.0 if a < b, else +0.0: static_cast<double>(a < b), formed in double registers. With SSE2
// (every x86-64) from the compare's all-ones mask, so the compiler has no boolean to turn into
// a branch.
inline double one_if_less(double a, double b) {
#if defined(__SSE2__)
  const __m128d mask = _mm_cmplt_sd(_mm_set_sd(a), _mm_set_sd(b));
  return _mm_cvtsd_f64(_mm_and_pd(mask, _mm_set_sd(1.0)));
#else
  return static_cast<double>(a < b);
#endif
}

// 1.0 unless a <= b, else +0.0: static_cast<double>(!(a <= b)), so a NaN gives 1.0 as the
// branch `if (a <= b) skip;` would not skip it (one_if_less(b, a) gives 0.0 for a NaN).
inline double one_unless_at_most(double a, double b) {
#if defined(__SSE2__)
  const __m128d mask = _mm_cmpnle_sd(_mm_set_sd(a), _mm_set_sd(b));
  return _mm_cvtsd_f64(_mm_and_pd(mask, _mm_set_sd(1.0)));
#else
  return static_cast<double>(!(a <= b));
#endif
}

}  // namespace stablerl::detail
