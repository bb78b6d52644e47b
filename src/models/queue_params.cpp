#include "stablerl/models/queue_params.hpp"

#include <fmt/format.h>

#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

RewardKind parse_reward_kind(std::string_view field, std::string_view text) {
  if (text == "bounded") return RewardKind::kBounded;
  if (text == "linear") return RewardKind::kLinear;
  throw Error(std::string(field), std::string(text), "bounded or linear");
}

SlotOrder parse_slot_order(std::string_view field, std::string_view text) {
  if (text == "service-first") return SlotOrder::kServiceFirst;
  if (text == "arrivals-first") return SlotOrder::kArrivalsFirst;
  throw Error(std::string(field), std::string(text), "service-first or arrivals-first");
}

std::string to_string(RewardKind kind) {
  return kind == RewardKind::kBounded ? "bounded" : "linear";
}

std::string to_string(SlotOrder order) {
  return order == SlotOrder::kServiceFirst ? "service-first" : "arrivals-first";
}

double queue_reward(RewardKind kind, const std::vector<double>& cost, State s) {
  double weighted = 0;
  for (std::size_t k = 0; k < s.size(); ++k) weighted += cost[k] * s[k];
  return kind == RewardKind::kBounded ? 1.0 / (1.0 + weighted) : -weighted;
}

std::vector<double> validated_costs(const std::vector<double>& given, std::size_t k) {
  std::vector<double> cost = given.empty() ? std::vector<double>(k, 1.0) : given;
  if (cost.size() != k)
    throw Error("cost", format_double_list(given), fmt::format("{} holding costs", k));
  cost_param().check(cost);
  return cost;
}

ParamDef reward_param(const std::string& fallback) {
  ParamDef d("reward", ParamType::kChoice);
  d.choices({"bounded", "linear"})
      .doc(
          "bounded: 1/(1 + sum c_k q_k), the paper's setting; linear: -sum c_k q_k (holding "
          "cost)");
  if (fallback.empty()) {
    d.derived().doc("bounded or linear (default: the network spec's)");
  } else {
    d.def(fallback);
  }
  return d;
}

ParamDef slot_order_param() {
  return ParamDef("slot_order", ParamType::kChoice)
      .choices({"service-first", "arrivals-first"})
      .def(std::string("service-first"))
      .doc(
          "service-first: a job arriving in a slot can be served from the next one; "
          "arrivals-first: arrivals join before service");
}

ParamDef cost_param() {
  return ParamDef("cost", ParamType::kDoubleList)
      .derived()
      // At most 1e12: weighted by queue lengths of up to 1e15, every cost sum stays finite.
      .range(0, 1e12, true, false)
      .doc("holding cost c_k > 0 of each class (default 1 each)");
}

ParamDef init_param(bool integral, const std::string& derived_help) {
  ParamDef d("init", ParamType::kDoubleList);
  // Up to 1e15: beyond 2^53 a double no longer counts by ones (q + 1 == q).
  d.derived().range(0, 1e15).doc("initial state " + derived_help);
  if (integral) d.integral();
  return d;
}

ParamDef buffer_param() {
  return ParamDef("buffer", ParamType::kInt)
      .def(std::int64_t{0})
      .at_least(0)
      .doc("0: unbounded buffers; M: arrivals to a buffer holding M jobs are lost");
}

}  // namespace stablerl
