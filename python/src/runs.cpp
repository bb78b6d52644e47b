// Simulations from Python: an object-level simulate() for models and policies built in Python
// (callables included), and run() by names through the library's run API, exactly as
// `stablerl run` does. Results come back as numpy arrays and typed objects.

#include <pybind11/numpy.h>

#include "bindings.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/aggregate.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/eval/stability.hpp"

namespace stablerl::py {
namespace {

// What a simulation returns to Python.
struct SimulationOutput {
  ModelPtr model;
  SimulationResult result;
  Aggregate aggregate;
  std::optional<StabilityReport> stability;
  std::string summary;  // summary.json's text, for run()
};

template <class T, class F>
pyb::array_t<T> per_row(const SimulationResult& r, std::size_t width, F value) {
  const std::size_t reps = r.reps.size();
  const std::size_t rows = reps ? r.reps.front().t.size() : 0;
  std::vector<pyb::ssize_t> shape{static_cast<pyb::ssize_t>(reps), static_cast<pyb::ssize_t>(rows)};
  if (width > 0) shape.push_back(static_cast<pyb::ssize_t>(width));
  pyb::array_t<T> out(shape);
  T* p = out.mutable_data();
  const std::size_t w = std::max<std::size_t>(width, 1);
  for (std::size_t i = 0; i < reps; ++i) {
    for (std::size_t j = 0; j < rows; ++j) {
      for (std::size_t k = 0; k < w; ++k) {
        p[(i * rows + j) * w + k] = j < r.reps[i].t.size() ? value(r.reps[i], j, k) : T{};
      }
    }
  }
  return out;
}

SimulationOutput finish(ModelPtr model, SimulationResult result) {
  SimulationOutput out;
  out.model = std::move(model);
  out.aggregate = aggregate(result);
  out.stability = diagnose_result(result);
  out.result = std::move(result);
  return out;
}

}  // namespace

void bind_runs(pyb::module_& m) {
  pyb::class_<MeanSe>(m, "MeanSe", "A mean over replications and its standard error.")
      .def_readonly("mean", &MeanSe::mean)
      .def_readonly("se", &MeanSe::se)
      .def("__repr__", [](const MeanSe& x) {
        return "MeanSe(mean=" + format_double(x.mean) + ", se=" + format_double(x.se) + ")";
      });
  pyb::class_<Aggregate>(m, "Aggregate", "Figures of a run over its replications.")
      .def_readonly("replications", &Aggregate::replications)
      .def_readonly("time_avg_l1", &Aggregate::time_avg_l1)
      .def_readonly("final_l1", &Aggregate::final_l1)
      .def_readonly("mean_reward", &Aggregate::mean_reward)
      .def_readonly("mean_reward_controlled", &Aggregate::mean_reward_controlled,
                    "The mean reward with control variates (nan unless simulate(..., "
                    "control_variates=True)).")
      .def_readonly("max_l1", &Aggregate::max_l1)
      .def_readonly("frac_above", &Aggregate::frac_above)
      .def_readonly("samples_per_decision", &Aggregate::samples_per_decision)
      .def_readonly("states_per_decision", &Aggregate::states_per_decision)
      .def_readonly("decisions_per_second", &Aggregate::decisions_per_second)
      .def_readonly("decisions", &Aggregate::decisions)
      .def_readonly("policy_section", &Aggregate::policy_section)
      .def_readonly("policy_figures", &Aggregate::policy_figures);
  pyb::class_<TailPoint>(m, "TailPoint")
      .def_readonly("b", &TailPoint::b)
      .def_readonly("p", &TailPoint::p)
      .def_readonly("lo", &TailPoint::lo)
      .def_readonly("hi", &TailPoint::hi)
      .def_readonly("se", &TailPoint::se);
  pyb::class_<ReturnTimes>(m, "ReturnTimes")
      .def_readonly("b", &ReturnTimes::b)
      .def_readonly("excursions", &ReturnTimes::excursions)
      .def_readonly("never_returned", &ReturnTimes::never_returned)
      .def_readonly("mean", &ReturnTimes::mean)
      .def_readonly("median", &ReturnTimes::median)
      .def_readonly("q90", &ReturnTimes::q90)
      .def_readonly("q99", &ReturnTimes::q99)
      .def_readonly("max", &ReturnTimes::max);
  pyb::class_<DriftBin>(m, "DriftBin")
      .def_readonly("lo", &DriftBin::from)
      .def_readonly("hi", &DriftBin::to)
      .def_readonly("mean_level", &DriftBin::mean_level)
      .def_readonly("count", &DriftBin::count)
      .def_readonly("drift", &DriftBin::drift)
      .def_readonly("se", &DriftBin::se);
  pyb::class_<Growth>(m, "Growth")
      .def_readonly("slope", &Growth::slope)
      .def_readonly("slope_lo", &Growth::slope_lo)
      .def_readonly("slope_hi", &Growth::slope_hi)
      .def_readonly("mean_level", &Growth::mean_level)
      .def_readonly("rise_over_window", &Growth::rise_over_window)
      .def_readonly("rise_threshold", &Growth::rise_threshold)
      .def_readonly("step_scale", &Growth::step_scale)
      .def_readonly("method", &Growth::method);
  pyb::class_<Envelope>(m, "Envelope")
      .def_readonly("max_norm_over_log2t", &Envelope::max_norm_over_log2t)
      .def_readonly("at_t", &Envelope::at_t);
  pyb::class_<StabilityReport>(m, "StabilityReport", "The stability diagnostics of a run.")
      .def_readonly("verdict", &StabilityReport::verdict)
      .def_readonly("reason", &StabilityReport::reason)
      .def_readonly("steps", &StabilityReport::steps)
      .def_readonly("replications", &StabilityReport::replications)
      .def_readonly("tail", &StabilityReport::tail)
      .def_readonly("return_times", &StabilityReport::return_times)
      .def_readonly("drift", &StabilityReport::drift)
      .def_readonly("growth", &StabilityReport::growth)
      .def_readonly("envelope", &StabilityReport::envelope);

  pyb::class_<SimulationOutput>(m, "Simulation", "What a simulation produced.")
      .def_property_readonly(
          "states",
          [](const SimulationOutput& o) -> pyb::array {
            const std::size_t d = o.model->dim();
            if (o.model->integer_states()) {
              return per_row<std::int64_t>(
                  o.result, d, [d](const ReplicationResult& r, std::size_t j, std::size_t k) {
                    return static_cast<std::int64_t>(r.states[j * d + k]);
                  });
            }
            return per_row<double>(o.result, d,
                                   [d](const ReplicationResult& r, std::size_t j, std::size_t k) {
                                     return r.states[j * d + k];
                                   });
          },
          "Kept states, shape (reps, kept steps, dim).")
      .def_property_readonly(
          "t",
          [](const SimulationOutput& o) {
            return per_row<std::uint64_t>(
                o.result, 0,
                [](const ReplicationResult& r, std::size_t j, std::size_t) { return r.t[j]; });
          })
      .def_property_readonly("actions",
                             [](const SimulationOutput& o) {
                               return per_row<std::int64_t>(
                                   o.result, 0,
                                   [](const ReplicationResult& r, std::size_t j, std::size_t) {
                                     return static_cast<std::int64_t>(r.actions[j]);
                                   });
                             })
      .def_property_readonly("rewards",
                             [](const SimulationOutput& o) {
                               return per_row<double>(o.result, 0,
                                                      [](const ReplicationResult& r, std::size_t j,
                                                         std::size_t) { return r.rewards[j]; });
                             })
      .def_property_readonly("samples",
                             [](const SimulationOutput& o) {
                               return per_row<std::uint64_t>(
                                   o.result, 0,
                                   [](const ReplicationResult& r, std::size_t j, std::size_t) {
                                     return r.samples[j];
                                   });
                             })
      .def_readonly("aggregate", &SimulationOutput::aggregate)
      .def_readonly("stability", &SimulationOutput::stability)
      .def_property_readonly("interrupted",
                             [](const SimulationOutput& o) { return o.result.interrupted; })
      .def_readonly("summary_json", &SimulationOutput::summary,
                    "summary.json's text (run() only; empty for simulate()).");

  m.def(
      "simulate",
      [](const PolicyHandle& policy, std::uint64_t steps, std::uint64_t reps, std::uint64_t seed,
         int threads, std::uint64_t every, std::vector<double> levels, const pyb::object& init,
         std::uint64_t warmup, bool control_variates) {
        SimulationConfig c;
        c.steps = steps;
        c.reps = reps;
        c.seed = seed;
        c.threads = threads;
        c.every = every;
        c.warmup = warmup;
        c.levels = std::move(levels);
        c.control_variates = control_variates;
        if (!init.is_none()) c.initial_state = to_state(init, *policy.model, "init");
        SimulationResult result;
        {
          pyb::gil_scoped_release release;
          result = stablerl::simulate(*policy.model, *policy.policy, c);
        }
        return finish(policy.model, std::move(result));
      },
      pyb::arg("policy"), pyb::arg("steps") = 1000, pyb::arg("reps") = 4, pyb::arg("seed") = 1,
      pyb::arg("threads") = 0, pyb::arg("every") = 1,
      pyb::arg("levels") = std::vector<double>{10, 20, 50}, pyb::arg("init") = pyb::none(),
      pyb::arg("warmup") = 0, pyb::arg("control_variates") = false,
      "Simulates the policy's model under it: R replications of T steps on streams keyed by "
      "(seed, r, t), identical for any thread count; the averages leave out the first `warmup` "
      "steps; control_variates=True also estimates the mean reward with shadow-function "
      "control variates (aggregate.mean_reward_controlled; models with explicit transitions).");

  m.def(
      "run",
      [](const std::string& model, const std::string& policy, const pyb::object& model_params,
         const pyb::object& policy_params, const pyb::object& run_params) {
        RunSpec spec;
        spec.model = model;
        spec.policy = policy;
        spec.model_params = to_param_map(model_params, "model_params");
        spec.policy_params = to_param_map(policy_params, "policy_params");
        apply_run_params(spec, to_param_map(run_params, "run_params"));
        spec.command = "python: stablerl.run(...)";
        RunResult r = prepare_run(spec);
        {
          pyb::gil_scoped_release release;
          simulate_run(r);
        }
        SimulationOutput out;
        out.summary = summary_json(r).dump(2, ' ', false, nlohmann::json::error_handler_t::replace);
        out.model = ModelPtr(std::move(r.model));
        out.aggregate = r.aggregate;
        out.stability = r.stability;
        out.result = std::move(r.simulation);
        return out;
      },
      pyb::arg("model"), pyb::arg("policy"), pyb::arg("model_params") = pyb::none(),
      pyb::arg("policy_params") = pyb::none(), pyb::arg("run_params") = pyb::none(),
      "A run by names, through the same run API as `stablerl run` (cost and memory guards, "
      "every default); run_params: steps, reps, seed, threads, every, levels, budget, delta, "
      "memory.");
}

}  // namespace stablerl::py
