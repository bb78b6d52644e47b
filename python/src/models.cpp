// Models by name or from a TOML file, batched sampling over numpy arrays, explicit transitions,
// the queueing structure, and the registries' listings.

#include <pybind11/numpy.h>

#include "bindings.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/rng.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl::py {
namespace {

Task task_of(const pyb::object& task) {
  if (pyb::isinstance<pyb::int_>(task)) return static_cast<Task>(task.cast<std::uint64_t>());
  const std::string t = pyb::str(task);
  if (t == "environment") return Task::kEnvironment;
  if (t == "planning") return Task::kPlanning;
  if (t == "action") return Task::kAction;
  if (t == "test") return Task::kTest;
  throw Error("task", t, "environment, planning, action, test or an integer");
}

pyb::list describe(const ParamSchema& schema) {
  pyb::list out;
  for (const auto& d : schema.defs()) {
    pyb::dict p;
    p["name"] = d.name();
    p["type"] = d.type_name();
    p["default"] = d.default_text() ? pyb::cast(*d.default_text()) : pyb::none();
    p["allowed"] = d.allowed();
    p["help"] = d.help();
    out.append(p);
  }
  return out;
}

template <class Entries>
pyb::dict describe_all(const Entries& entries) {
  pyb::dict out;
  for (const auto& e : entries) {
    pyb::dict d;
    d["description"] = e.description;
    d["params"] = describe(e.params);
    out[pyb::str(e.name)] = d;
  }
  return out;
}

pyb::dict params_dict(const ParamMap& m) {
  pyb::dict out;
  for (const auto& [k, v] : m) out[pyb::str(k)] = v;
  return out;
}

// (next_states, rewards) for n (state, action) pairs drawn from one stream, in order.
pyb::tuple sample(const Model& model, const pyb::object& states, const pyb::object& actions,
                  Rng& rng) {
  const std::size_t d = model.dim();
  auto s = pyb::array_t<double, pyb::array::c_style | pyb::array::forcecast>::ensure(states);
  auto a = pyb::array_t<std::int64_t, pyb::array::c_style | pyb::array::forcecast>::ensure(actions);
  if (!s || (s.ndim() != 1 && s.ndim() != 2) ||
      s.shape(s.ndim() - 1) != static_cast<pyb::ssize_t>(d)) {
    throw Error("states", std::string(pyb::str(states.attr("__class__").attr("__name__"))),
                "an array of shape (n, " + std::to_string(d) + ") or (" + std::to_string(d) + ",)");
  }
  const std::size_t n = s.ndim() == 1 ? 1 : static_cast<std::size_t>(s.shape(0));
  if (!a || a.ndim() > 1 || (a.ndim() == 1 && static_cast<std::size_t>(a.size()) != n)) {
    throw Error("actions", std::string(pyb::str(actions)),
                "one action per state: an int or an array of shape (" + std::to_string(n) + ",)");
  }
  for (pyb::ssize_t i = 0; i < a.size(); ++i) {
    if (a.data()[i] < 0 || a.data()[i] >= static_cast<std::int64_t>(model.num_actions())) {
      throw Error("actions", std::to_string(a.data()[i]),
                  "actions in [0, " + std::to_string(model.num_actions()) + ")");
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!model.valid_state(State(s.data() + i * d, d))) {
      throw Error("states", "row " + std::to_string(i), "states of model " + model.name());
    }
  }
  pyb::array_t<double> next({static_cast<pyb::ssize_t>(n), static_cast<pyb::ssize_t>(d)});
  pyb::array_t<double> rewards(static_cast<pyb::ssize_t>(n));
  double* out = next.mutable_data();
  double* r = rewards.mutable_data();
  const double* in = s.data();
  const std::int64_t* act = a.data();
  const bool one_action = a.ndim() == 0;
  {
    pyb::gil_scoped_release release;
    for (std::size_t i = 0; i < n; ++i) {
      const auto ai = static_cast<std::size_t>(one_action ? act[0] : act[i]);
      model.sample(State(in + i * d, d), ai, 1, rng, std::span<double>(out + i * d, d),
                   std::span<double>(r + i, 1));
    }
  }
  if (s.ndim() == 1) return pyb::make_tuple(next.attr("reshape")(d), rewards);
  return pyb::make_tuple(next, rewards);
}

pyb::object queueing_info(const Model& model) {
  const QueueingModel* q = model.queueing();
  if (!q) return pyb::none();
  const std::size_t k = q->num_classes(), s = q->num_servers();
  pyb::array_t<double> lambda(static_cast<pyb::ssize_t>(k)), cost(static_cast<pyb::ssize_t>(k));
  pyb::array_t<double> mu({static_cast<pyb::ssize_t>(s), static_cast<pyb::ssize_t>(k)});
  pyb::array_t<double> route({static_cast<pyb::ssize_t>(k), static_cast<pyb::ssize_t>(k)});
  for (std::size_t i = 0; i < k; ++i) {
    lambda.mutable_data()[i] = q->arrival_rate(i);
    cost.mutable_data()[i] = q->holding_cost(i);
    for (std::size_t j = 0; j < k; ++j) route.mutable_data()[i * k + j] = q->routing(i, j);
    for (std::size_t v = 0; v < s; ++v) mu.mutable_data()[v * k + i] = q->service_rate(v, i);
  }
  pyb::dict out;
  out["num_classes"] = k;
  out["num_servers"] = s;
  out["arrival_rates"] = lambda;
  out["service_rates"] = mu;
  out["holding_costs"] = cost;
  out["routing"] = route;
  return out;
}

// The traffic equations: effective arrival rates and per-server loads (networks), or the one
// server's load (single-server models).
pyb::object loads(const Model& model) {
  if (const auto* net = dynamic_cast<const Network*>(&model)) {
    const TrafficReport t = traffic_equations(net->spec());
    pyb::dict out;
    out["arrival"] = t.arrival;
    out["load"] = t.load;
    out["flexible"] = t.flexible;
    return out;
  }
  if (const auto* ss = dynamic_cast<const SingleServer*>(&model)) {
    pyb::dict out;
    out["arrival"] = ss->parameters().lambda;
    out["load"] = std::vector<double>{ss->load()};
    out["flexible"] = std::vector<std::size_t>{};
    return out;
  }
  return pyb::none();
}

}  // namespace

void bind_models(pyb::module_& m) {
  pyb::class_<Rng>(m, "Rng",
                   "A keyed random stream (PCG64): the same key gives the same numbers everywhere.")
      .def(pyb::init(
               [](std::uint64_t seed, std::uint64_t replication, std::uint64_t step,
                  const pyb::object& task) { return Rng(seed, replication, step, task_of(task)); }),
           pyb::arg("seed"), pyb::arg("replication") = 0, pyb::arg("step") = 0,
           pyb::arg("task") = "test")
      .def("uniform", &Rng::uniform, "Uniform on [0, 1) with 53 random bits.")
      .def("below", &Rng::below, pyb::arg("n"), "Uniform integer in [0, n), unbiased.")
      .def("next_u64", &Rng::next_u64, "64 random bits.");

  pyb::class_<Model, ModelPtr>(m, "Model", "A generative model of a system (see make_model).")
      .def_property_readonly("name", &Model::name)
      .def_property_readonly(
          "params", [](const Model& x) { return params_dict(x.params()); },
          "Every parameter in use, defaults included.")
      .def_property_readonly("dim", &Model::dim, "Dimension of the state.")
      .def_property_readonly("num_actions", &Model::num_actions)
      .def_property_readonly("action_names",
                             [](const Model& x) {
                               std::vector<std::string> out;
                               for (std::size_t a = 0; a < x.num_actions(); ++a) {
                                 out.push_back(x.action_name(a));
                               }
                               return out;
                             })
      .def_property_readonly("reward_bounds",
                             [](const Model& x) {
                               const RewardBounds b = x.reward_bounds();
                               return pyb::make_tuple(b.lo, b.hi);
                             })
      .def_property_readonly("integer_states", &Model::integer_states,
                             "Whether states are job counts (observations are then int64).")
      .def_property_readonly("initial_state",
                             [](const Model& x) {
                               const std::vector<double> s = x.initial_state();
                               return state_array(x, s);
                             })
      .def_property_readonly("has_transitions", &Model::has_transitions)
      .def(
          "sample",
          [](const Model& x, const pyb::object& states, const pyb::object& actions,
             const pyb::object& rng) {
            if (pyb::isinstance<Rng>(rng)) return sample(x, states, actions, rng.cast<Rng&>());
            Rng local(rng.cast<std::uint64_t>());
            return sample(x, states, actions, local);
          },
          pyb::arg("states"), pyb::arg("actions"), pyb::arg("rng"),
          "Next states and rewards of each (state, action) pair: states (n, d) or (d,), "
          "actions (n,) or an int, rng an Rng or an int seed. Returns (next_states, rewards).")
      .def(
          "transitions",
          [](const Model& x, const pyb::object& state, std::size_t action) {
            const std::vector<double> s = to_state(state, x, "state");
            if (action >= x.num_actions()) {
              throw Error("action", std::to_string(action),
                          "an action in [0, " + std::to_string(x.num_actions()) + ")");
            }
            Transitions tr;
            if (!x.transitions(s, action, tr)) {
              throw Error("model", x.name(), "a model with explicit transitions");
            }
            pyb::array_t<double> prob(static_cast<pyb::ssize_t>(tr.size()));
            std::copy(tr.prob.begin(), tr.prob.end(), prob.mutable_data());
            pyb::array_t<double> next(
                {static_cast<pyb::ssize_t>(tr.size()), static_cast<pyb::ssize_t>(x.dim())});
            std::copy(tr.states.begin(), tr.states.end(), next.mutable_data());
            return pyb::make_tuple(prob, next, tr.reward);
          },
          pyb::arg("state"), pyb::arg("action"),
          "The exact next-state distribution: (probabilities, next_states, reward).")
      .def_property_readonly("queueing", &queueing_info,
                             "Classes, servers, rates, costs and routing (None if not a queueing "
                             "model).")
      .def("loads", &loads,
           "Traffic equations: effective arrival rates, server loads, flexible classes.")
      .def("__repr__", [](const Model& x) {
        return "<stablerl.Model " + format_component_spec(x.name(), x.params()) + ">";
      });

  m.def(
      "make_model",
      [](const std::string& name, const pyb::object& params) -> ModelPtr {
        ComponentSpec spec = parse_component_spec(name, "model");
        for (const auto& [k, v] : to_param_map(params, "params")) {
          if (spec.params.count(k)) throw Error(k, v, "a value set once (the spec sets it too)");
          spec.params[k] = v;
        }
        return builtin_models().create(spec);
      },
      pyb::arg("name"), pyb::arg("params") = pyb::none(),
      "A model by name or spec, e.g. make_model('lu_kumar', params={'reward': 'linear'}).");
  m.def(
      "load_network",
      [](const std::string& path, const pyb::object& params) -> ModelPtr {
        ParamMap p = to_param_map(params, "params");
        p["spec"] = path;
        return builtin_models().create("network", p);
      },
      pyb::arg("path"), pyb::arg("params") = pyb::none(),
      "A queueing network from a TOML file (or a built-in network's name).");
  m.def("model_names", [] { return builtin_models().names(); });
  m.def("policy_names", [] { return builtin_policies().names(); });
  m.def("oracle_names", [] { return builtin_oracles().names(); });
  m.def("network_names", [] { return builtin_network_names(); });
  m.def(
      "describe",
      [](const std::string& kind) -> pyb::dict {
        if (kind == "models") return describe_all(builtin_models().entries());
        if (kind == "policies") return describe_all(builtin_policies().entries());
        if (kind == "oracles") return describe_all(builtin_oracles().entries());
        throw Error("kind", kind, "models, policies or oracles");
      },
      pyb::arg("kind"), "Every registered model, policy or oracle with its typed parameters.");
}

}  // namespace stablerl::py
