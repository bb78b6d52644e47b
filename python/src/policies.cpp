// Policies and oracles by name with their parameters, a Python callable as a policy, and the
// exact solution of a truncated model.

#include <pybind11/functional.h>
#include <pybind11/numpy.h>

#include <cmath>

#include "bindings.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/quadratic_file.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl::py {
namespace {

// A Python function of the state as a policy (the slow path: one call per decision, under the
// GIL). Clones share the function; the last owner releases it holding the GIL, so clones may
// live on the simulator's worker threads.
class CallablePolicy final : public Policy {
 public:
  CallablePolicy(const Model& model, pyb::object fn, std::string name)
      : model_(model),
        fn_(new pyb::object(std::move(fn)),
            [](pyb::object* p) {
              pyb::gil_scoped_acquire gil;
              delete p;
            }),
        name_(std::move(name)) {}
  std::string name() const override { return name_; }
  Decision decide(State s, Rng&, Rng&) override {
    pyb::gil_scoped_acquire gil;
    pyb::object r = (*fn_)(state_array(model_, s));
    const auto a = r.cast<std::int64_t>();
    if (a < 0 || a >= static_cast<std::int64_t>(model_.num_actions())) {
      throw Error("policy " + name_, std::to_string(a),
                  "an action in [0, " + std::to_string(model_.num_actions()) + ")");
    }
    Decision d;
    d.action = static_cast<std::size_t>(a);
    return d;
  }
  std::unique_ptr<Policy> clone() const override { return std::make_unique<CallablePolicy>(*this); }

 private:
  const Model& model_;
  std::shared_ptr<pyb::object> fn_;
  std::string name_;
};

// A Model object, or a model spec string ("two_queue(lambda=[0.7,0.155])").
ModelPtr as_model(const pyb::object& x) {
  if (pyb::isinstance<pyb::str>(x)) {
    return ModelPtr(builtin_models().create(parse_component_spec(x.cast<std::string>(), "model")));
  }
  return x.cast<ModelPtr>();
}

pyb::dict params_dict(const ParamMap& m) {
  pyb::dict out;
  for (const auto& [k, v] : m) out[pyb::str(k)] = v;
  return out;
}

// An oracle with the model it reads.
struct OracleHandle {
  ModelPtr model;
  std::shared_ptr<Oracle> oracle;
};

pyb::array_t<double> shaped(const std::vector<double>& values, std::vector<pyb::ssize_t> shape) {
  pyb::array_t<double> out(shape);
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

}  // namespace

void bind_policies(pyb::module_& m) {
  pyb::class_<PolicyHandle>(m, "Policy", "A policy bound to a model (see make_policy).")
      .def_property_readonly("name", [](const PolicyHandle& h) { return h.policy->name(); })
      .def_property_readonly("params",
                             [](const PolicyHandle& h) { return params_dict(h.policy->params()); })
      .def_property_readonly("model", [](const PolicyHandle& h) { return h.model; })
      .def_property_readonly(
          "samples_per_decision",
          [](const PolicyHandle& h) { return h.policy->expected_samples_per_decision(); },
          "The cost guard's estimate (an upper bound) of the samples one decision draws.")
      .def(
          "decide",
          [](PolicyHandle& h, const pyb::object& state, std::uint64_t seed,
             std::uint64_t replication, std::uint64_t step) {
            const std::vector<double> s = to_state(state, *h.model, "state");
            Rng plan(seed, replication, step, Task::kPlanning);
            Rng act(seed, replication, step, Task::kAction);
            Decision d;
            {
              pyb::gil_scoped_release release;
              d = h.policy->decide(s, plan, act);
            }
            pyb::dict info;
            info["samples"] = d.samples;
            info["states"] = d.states;
            return pyb::make_tuple(d.action, info);
          },
          pyb::arg("state"), pyb::arg("seed") = 1, pyb::arg("replication") = 0,
          pyb::arg("step") = 0,
          "(action, info) at `state`, drawing from the streams (seed, replication, step) that "
          "`stablerl run` uses at that step.")
      .def(
          "save",
          [](const PolicyHandle& h, const std::string& path) {
            save_quadratic_policy(path, quadratic_policy_file(*h.model, *h.policy, "policy"),
                                  "path");
          },
          pyb::arg("path"),
          "Writes a quadratic, policy-search or planner policy to `path` (what `stablerl run "
          "--save-policy` writes); stablerl.load_policy(model, path) runs it again.")
      .def("__repr__",
           [](const PolicyHandle& h) { return "<stablerl.Policy " + h.policy->name() + ">"; });

  m.def(
      "load_policy",
      [](const pyb::object& model_or_name, const std::string& path) {
        const ModelPtr model = as_model(model_or_name);
        auto policy = builtin_policies().create(*model, "quadratic", {{"file", path}});
        return PolicyHandle{model, std::shared_ptr<Policy>(std::move(policy))};
      },
      pyb::arg("model"), pyb::arg("path"),
      "The policy a file from Policy.save or `stablerl run --save-policy` holds, on `model` "
      "(refused for another model, naming both).");

  m.def(
      "make_policy",
      [](const pyb::object& model_or_name, const pyb::object& spec, const pyb::object& params,
         double budget) {
        const ModelPtr model = as_model(model_or_name);
        if (PyCallable_Check(spec.ptr()) && !pyb::isinstance<pyb::str>(spec)) {
          const std::string name = pyb::hasattr(spec, "__name__")
                                       ? std::string(pyb::str(spec.attr("__name__")))
                                       : std::string("python");
          return PolicyHandle{model, std::make_shared<CallablePolicy>(*model, spec, name)};
        }
        // NaN would switch the cost guard off (every comparison with it is false).
        if (!(budget > 0)) throw Error("budget", format_double(budget), "a number > 0");
        PolicyContext context;
        context.budget = budget;
        context.memory = default_memory_limit();
        auto policy = builtin_policies().create(*model, spec.cast<std::string>(),
                                                to_param_map(params, "params"), context);
        return PolicyHandle{model, std::shared_ptr<Policy>(std::move(policy))};
      },
      pyb::arg("model"), pyb::arg("spec"), pyb::arg("params") = pyb::none(),
      pyb::arg("budget") = 1e8,
      "A policy by name or spec ('maxweight', 'priority:2,1', 'sparse-sampling(C=8)'), with "
      "params as a dict; or a Python callable state -> action (the slow path).");

  pyb::class_<OracleHandle>(m, "Oracle", "A Monte Carlo oracle (see make_oracle).")
      .def_property_readonly("kind", [](const OracleHandle& h) { return h.oracle->kind(); })
      .def_property_readonly("params",
                             [](const OracleHandle& h) { return params_dict(h.oracle->params()); })
      .def(
          "q_values",
          [](OracleHandle& h, const pyb::object& state, std::uint64_t seed,
             std::uint64_t replication, std::uint64_t step) {
            const std::vector<double> s = to_state(state, *h.model, "state");
            Rng rng(seed, replication, step, Task::kPlanning);
            OracleEstimate est;
            {
              pyb::gil_scoped_release release;
              est = h.oracle->estimate(s, rng);
            }
            pyb::dict out;
            out["q"] = shaped(est.q, {static_cast<pyb::ssize_t>(est.q.size())});
            out["samples"] = est.samples;
            out["distinct_states"] = est.distinct_states;
            out["nodes"] = est.nodes;
            return out;
          },
          pyb::arg("state"), pyb::arg("seed") = 1, pyb::arg("replication") = 0,
          pyb::arg("step") = 0,
          "The oracle's Q estimates at `state` with what they cost: {q, samples, "
          "distinct_states, nodes}.");
  m.def(
      "make_oracle",
      [](const pyb::object& model_or_name, const std::string& spec, const pyb::object& params,
         double budget) {
        const ModelPtr model = as_model(model_or_name);
        ComponentSpec c = parse_component_spec(spec, "oracle");
        for (const auto& [k, v] : to_param_map(params, "params")) c.params[k] = v;
        // The run's guards: samples per call and memory, before anything is allocated.
        return OracleHandle{model, std::shared_ptr<Oracle>(builtin_oracles().create(
                                       *model, c, {}, budget, default_memory_limit()))};
      },
      pyb::arg("model"), pyb::arg("spec"), pyb::arg("params") = pyb::none(),
      pyb::arg("budget") = 1e8,
      "An oracle by name: 'vanilla' (Section 3.1) or 'grid' (Section 3.2).");

  m.def(
      "solve",
      [](const pyb::object& model_or_name, std::int64_t cap, double gamma, bool average,
         const std::string& lost_jobs) {
        const ModelPtr model = as_model(model_or_name);
        auto box = truncate(*model, cap);
        if (lost_jobs != "block" && lost_jobs != "charge") {
          throw Error("lost_jobs", lost_jobs, "block or charge");
        }
        const LostJobs lost = lost_jobs == "charge" ? LostJobs::kCharge : LostJobs::kBlock;
        ValueIterationSolution sol;
        {
          pyb::gil_scoped_release release;
          if (average) {
            AverageConfig c{cap};
            c.lost_jobs = lost;
            sol = solve_average(*box, c);
          } else {
            ValueIterationConfig c{gamma, cap};
            c.lost_jobs = lost;
            sol = solve_discounted(*box, c);
          }
        }
        std::vector<pyb::ssize_t> shape(sol.dim, static_cast<pyb::ssize_t>(cap + 1));
        std::vector<pyb::ssize_t> qshape = shape;
        qshape.push_back(static_cast<pyb::ssize_t>(sol.actions));
        pyb::array_t<std::int64_t> policy(shape);
        std::copy(sol.policy.begin(), sol.policy.end(), policy.mutable_data());
        pyb::dict out;
        out[average ? "bias" : "value"] = shaped(sol.v, shape);
        if (!sol.q.empty()) out["q"] = shaped(sol.q, qshape);
        out["policy"] = policy;
        out["iterations"] = sol.iterations;
        out["cap"] = cap;
        if (average) {
          out["gain"] = sol.gain;
          out["gain_lower"] = sol.gain_lower;
          out["gain_upper"] = sol.gain_upper;
        } else {
          out["gamma"] = gamma;
          out["error_bound"] = sol.error_bound;
        }
        return out;
      },
      pyb::arg("model"), pyb::arg("cap"), pyb::arg("gamma") = 0.9, pyb::arg("average") = false,
      pyb::arg("lost_jobs") = "block",
      "The exact optimum of the model truncated to {0..cap}^d: value (or bias), Q (boxes of at "
      "most 2^25 state-action pairs), policy tables indexed by state, and the gain with its "
      "certified bounds gain_lower, gain_upper (average) or the error bound (discounted). "
      "lost_jobs: 'block' (arrivals to a full buffer are lost at no cost) or 'charge' (each "
      "costs its least holding cost in the untruncated system; linear rewards).");
}

}  // namespace stablerl::py
