#pragma once
// The total mass and the mean next state of an explicit transition distribution, for tests that
// check a model's transitions against closed forms.

#include <cstddef>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl::testing {

struct TransitionMoments {
  double mass = 0;
  std::vector<double> mean;  ///< sum_i prob_i s'_i, per coordinate
};

inline TransitionMoments transition_moments(const Transitions& t, std::size_t dim) {
  TransitionMoments m;
  m.mean.assign(dim, 0.0);
  for (std::size_t i = 0; i < t.size(); ++i) {
    m.mass += t.prob[i];
    for (std::size_t k = 0; k < dim; ++k) m.mean[k] += t.prob[i] * t.states[i * dim + k];
  }
  return m;
}

}  // namespace stablerl::testing
