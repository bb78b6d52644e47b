#pragma once
// Internal: registry entries defined beside the components they build.

#include "stablerl/planning/policy_registry.hpp"

namespace stablerl::detail {

/// q-learning and model-based-q.
void add_tabular_learners(PolicyRegistry& r);

}  // namespace stablerl::detail
