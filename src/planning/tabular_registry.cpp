// Registry entries of the tabular learners (q-learning, model-based-q).

#include <fmt/format.h>

#include "registry_parts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/q_learning.hpp"

namespace stablerl::detail {
namespace {

ParamSchema tabular_params() {
  const TabularConfig d;
  return ParamSchema{
      ParamDef("cap", ParamType::kInt)
          .def(d.cap)
          .at_least(1)
          .doc("queue cap M of the learner's table: the box {0..M}^d"),
      ParamDef("gamma", ParamType::kDouble)
          .def(d.gamma)
          .open_range(0, 1)
          .doc("discount factor in (0, 1)"),
      ParamDef("train_steps", ParamType::kUInt)
          .def(std::to_string(d.train_steps))
          .range(1, 1e10)  // 1e19 was accepted: centuries of training, no guard
          .doc("steps of the training trajectory (on the model truncated at cap)"),
      ParamDef("epsilon", ParamType::kDouble)
          .def(d.epsilon)
          .range(0, 1)
          .doc("probability of a uniformly random action while training"),
      ParamDef("step_exponent", ParamType::kDouble)
          .def(d.step_exponent)
          .range(0.5, 1, true, false)
          .doc("omega in (1/2, 1]: the n-th update of a pair has step size (1 + n)^-omega"),
      ParamDef("train_seed", ParamType::kUInt)
          .def(std::to_string(d.seed))
          .doc("stream of the training trajectory"),
      ParamDef("train_start", ParamType::kIntList)
          .derived()
          .doc("state the training starts from (default: the model's initial state, clamped "
               "to the box)"),
      ParamDef("default_action", ParamType::kInt)
          .def(std::int64_t{0})
          .at_least(0)
          .doc("the action outside the box (action 0: on two_queue serve queue 1, on a network "
               "idle)")};
}

TabularConfig config_of(const Params& p) {
  TabularConfig c;
  c.cap = p.integer("cap");
  c.gamma = p.real("gamma");
  c.train_steps = p.count("train_steps");
  c.epsilon = p.real("epsilon");
  c.step_exponent = p.real("step_exponent");
  c.seed = p.count("train_seed");
  if (p.has("train_start")) {
    for (std::int64_t v : p.int_list("train_start")) c.start.push_back(static_cast<double>(v));
  }
  return c;
}

void add_learner(PolicyRegistry& r, const std::string& name, const std::string& description,
                 bool model_based) {
  r.add({name,
         description,
         tabular_params(),
         "",
         needs_truncation,
         {},
         [name, model_based](const Model& m, const Params& p,
                             const PolicyContext&) -> std::unique_ptr<Policy> {
           const TabularConfig c = config_of(p);
           const std::int64_t a = p.integer("default_action");
           if (static_cast<std::size_t>(a) >= m.num_actions()) {
             throw Error("default_action", std::to_string(a),
                         fmt::format("an action of {}: 0 to {}", m.name(), m.num_actions() - 1));
           }
           auto box = truncate(m, c.cap);
           auto table = std::make_shared<const TabularSolution>(
               model_based ? train_model_based(*box, c) : train_q_learning(*box, c));
           ParamMap recorded = p.texts();
           recorded["visited_states"] = std::to_string(table->visited_states);
           return std::make_unique<TabularPolicy>(name, std::move(table),
                                                  static_cast<std::size_t>(a), std::move(recorded));
         },
         [model_based](const Model& m, const Params& p, const PolicyContext&) {
           double pairs = static_cast<double>(m.num_actions());
           for (std::size_t k = 0; k < m.dim(); ++k) {
             pairs *= static_cast<double>(p.integer("cap") + 1);
           }
           // Q and visits per pair; the model-based learner also counts transitions (at most
           // one entry per training step) and solves the empirical MDP.
           double bytes = pairs * 12;
           if (model_based) {
             bytes += static_cast<double>(p.count("train_steps")) * 64 + pairs * 40;
           }
           return MemoryEstimate{bytes, 0};
         }});
}

}  // namespace

void add_tabular_learners(PolicyRegistry& r) {
  add_learner(r, "q-learning",
              "tabular Q-learning on the box {0..cap}^d, trained before the run along one "
              "epsilon-greedy trajectory, greedy inside the box, default_action outside (the "
              "paper's Section 1 foil)",
              false);
  add_learner(r, "model-based-q",
              "the transitions of q-learning's trajectory counted, the empirical MDP on the "
              "box solved by value iteration; default_action outside",
              true);
}

}  // namespace stablerl::detail
