#pragma once
// What the queueing models share: the reward kinds, the slot order, the holding-cost reward, and
// the typed descriptions of the parameters every queueing model takes (reward, cost, init,
// buffer), declared once here so that their ranges and help read the same everywhere.

#include <string>
#include <string_view>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl {

/// The reward kinds of the queueing models.
enum class RewardKind { kBounded, kLinear };
/// Whether arrivals join before or after service within a slot.
enum class SlotOrder { kServiceFirst, kArrivalsFirst };

RewardKind parse_reward_kind(std::string_view field, std::string_view text);
SlotOrder parse_slot_order(std::string_view field, std::string_view text);
std::string to_string(RewardKind kind);
std::string to_string(SlotOrder order);

/// The reward of the queueing models, a function of the state only: bounded 1/(1 + sum c_k s_k)
/// or linear -sum c_k s_k.
double queue_reward(RewardKind kind, const std::vector<double>& cost, State s);
/// Holding costs with the default (1 each) filled in when `given` is empty; throws
/// stablerl::Error naming cost or cost[k] unless there are k of them, each > 0.
std::vector<double> validated_costs(const std::vector<double>& given, std::size_t k);

/// reward: bounded or linear (default `fallback`, or derived when fallback is empty).
ParamDef reward_param(const std::string& fallback = "bounded");
/// slot_order: service-first (default) or arrivals-first.
ParamDef slot_order_param();
/// cost: holding costs c_k > 0, derived (1 each) when left out.
ParamDef cost_param();
/// init: the initial state, derived (empty system) when left out; integral for job counts.
ParamDef init_param(bool integral, const std::string& derived_help);
/// buffer: 0 (unbounded) or M, arrivals to a buffer holding M jobs are lost.
ParamDef buffer_param();

}  // namespace stablerl
