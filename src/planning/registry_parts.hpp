#pragma once
// Internal: registry entries defined beside the components they build.

#include <memory>

#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl::detail {

/// q-learning and model-based-q.
void add_tabular_learners(PolicyRegistry& r);
/// rollout.
void add_rollout_policies(PolicyRegistry& r);
/// quadratic, policy-search and planner (the recommended configuration: policy-search).
void add_quadratic_policies(PolicyRegistry& r);

/// The planners' gamma_time and work_conserving parameters (their one definition).
ParamDef gamma_time_param();
ParamDef work_conserving_param();
/// The work-conserving view the work_conserving parameter asks for on `m` (nullptr: none).
std::shared_ptr<const WorkConservingModel> work_conserving_view(const Model& m, const Params& p);
/// `p` with gamma replaced by the per-event value of gamma_time, where that is set: one event
/// lasts 1 / B time units, B = the model's events per unit time.
Params with_gamma_time(const Model& m, const Params& p);

}  // namespace stablerl::detail
