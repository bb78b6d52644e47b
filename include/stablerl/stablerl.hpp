#pragma once
// Everything a program that uses stablerl as a library needs: models and their registry,
// policies, oracles and theirs, the run API, experiments, reports and run folders.
// Link stablerl::stablerl (find_package(stablerl) after `cmake --install`).

#include "stablerl/core/error.hpp"
#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/core/rng.hpp"
#include "stablerl/core/theory.hpp"
#include "stablerl/core/version.hpp"
#include "stablerl/eval/aggregate.hpp"
#include "stablerl/eval/experiment.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/network_spec.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"
#include "stablerl/planning/oracle.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/q_learning.hpp"
#include "stablerl/planning/value_iteration.hpp"
