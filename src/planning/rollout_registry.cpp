// The rollout policies' registry entries and the planner parameters they share with the
// sampled-tree planners.

#include <fmt/format.h>

#include <cmath>

#include "registry_parts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/oracle.hpp"
#include "stablerl/planning/rollout_policy.hpp"

namespace stablerl::detail {

ParamDef gamma_time_param() {
  return ParamDef("gamma_time", ParamType::kDouble)
      .derived()
      .open_range(0, 1)
      .doc(
          "planners: the discount per unit of time; when set, gamma per event is "
          "gamma_time^(1/B), B the events per unit of time (a uniformized network's rate, 1 "
          "for slotted models), so the horizon means the same time at any B");
}

ParamDef work_conserving_param() {
  return ParamDef("work_conserving", ParamType::kChoice)
      .choices({"auto", "on", "off"})
      .def(std::string("auto"))
      .doc(
          "planners: plan and act only with actions that keep every server busy while a class "
          "it can serve holds jobs (idling ones act as the server's nonempty class of largest "
          "c mu); auto: on for queueing models with several servers (the networks), off "
          "otherwise (the paper's setting)");
}

std::shared_ptr<const WorkConservingModel> work_conserving_view(const Model& m, const Params& p) {
  const std::string wc = p.text("work_conserving");
  if (wc == "on" || (wc == "auto" && m.queueing() && m.queueing()->num_servers() > 1)) {
    return std::make_shared<const WorkConservingModel>(m);
  }
  return nullptr;
}

Params with_gamma_time(const Model& m, const Params& p) {
  Params out = p;
  if (!p.has("gamma_time")) return out;
  const double gamma_time = p.real("gamma_time");
  const double events_per_time = m.queueing() ? m.queueing()->time_scale() : 1.0;
  const double gamma = std::pow(gamma_time, 1.0 / events_per_time);
  if (!(gamma < 1.0)) {
    throw Error("gamma_time", format_double(gamma_time),
                fmt::format("a discount per unit time whose per-event value gamma_time^(1/{}) "
                            "stays below 1 in double precision",
                            format_double(events_per_time)));
  }
  out.set("gamma", gamma, format_double(gamma));
  return out;
}

namespace {

void add_rollout(PolicyRegistry& r, const std::string& name, const std::string& description,
                 std::int64_t width, std::int64_t steps) {
  ParamSchema params{
      ParamDef("C", ParamType::kInt).def(width).at_least(1).doc("rollouts per action"),
      ParamDef("gamma", ParamType::kDouble)
          .def(0.99)
          .open_range(0, 1)
          .doc("discount factor per step of the rollouts"),
      gamma_time_param(),
      ParamDef("rollout_policy", ParamType::kString)
          .def(std::string("maxweight"))
          .policy_spec({}, false)
          .doc("the base policy the rollouts follow (one that does not plan)"),
      ParamDef("rollout_steps", ParamType::kInt)
          .def(steps)
          .range(1, 1e7)
          .doc("steps L of each rollout"),
      ParamDef("margin", ParamType::kDouble)
          .def(1.0)
          .at_least(0)
          .doc("keep the base policy's action unless the best beats it by this many standard "
               "errors of the paired rollout differences (0: plain argmax)"),
      ParamDef("crn", ParamType::kBool)
          .def(true)
          .doc("common random numbers: rollout i of every action on the same stream"),
      work_conserving_param()};
  auto cost = [](const Model& m, const Params& p, const PolicyContext&) {
    return static_cast<double>(m.num_actions()) * static_cast<double>(p.integer("C")) *
           static_cast<double>(p.integer("rollout_steps") + 1);
  };
  r.add({name,
         description,
         params,
         "",
         {},
         cost,
         [name](const Model& m, const Params& given,
                const PolicyContext&) -> std::unique_ptr<Policy> {
           const Params p = with_gamma_time(m, given);
           std::shared_ptr<const WorkConservingModel> view = work_conserving_view(m, p);
           const Model& plan = view ? static_cast<const Model&>(*view) : m;
           RolloutConfig c;
           c.width = p.integer("C");
           c.steps = p.integer("rollout_steps");
           c.gamma = p.real("gamma");
           c.margin = p.real("margin");
           c.crn = p.flag("crn");
           auto policy = std::make_unique<RolloutPolicy>(
               m, make_base_policy(plan, p.text("rollout_policy")), c, view);
           policy->set_name(name);
           return policy;
         }});
}

}  // namespace

void add_rollout_policies(PolicyRegistry& r) {
  add_rollout(r, "rollout",
              "rollout policy improvement: one step ahead over every action, C rollouts of the "
              "base policy (rollout_policy) for rollout_steps steps, common random numbers; the "
              "best action where it beats the base's by `margin` standard errors",
              8, 200);
}

}  // namespace stablerl::detail
