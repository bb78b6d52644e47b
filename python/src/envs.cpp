// The environment cores behind stablerl.Env and stablerl.VectorEnv (python/stablerl/_env.py
// adds the Gymnasium protocol): stepping happens in C++, a whole vector of environments per
// call with the GIL released.

#include <pybind11/numpy.h>
#include <time.h>

#include "bindings.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/env.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl::py {
namespace {

struct EnvCore {
  ModelPtr model;
  Env env;
};

struct VectorEnvCore {
  ModelPtr model;
  VectorEnv env;
};

pyb::array observations(const Model& model, std::span<const double> flat, std::size_t n) {
  const std::size_t d = model.dim();
  std::vector<pyb::ssize_t> shape{static_cast<pyb::ssize_t>(n), static_cast<pyb::ssize_t>(d)};
  if (model.integer_states()) {
    pyb::array_t<std::int64_t> out(shape);
    std::int64_t* p = out.mutable_data();
    for (std::size_t i = 0; i < flat.size(); ++i) p[i] = static_cast<std::int64_t>(flat[i]);
    return out;
  }
  pyb::array_t<double> out(shape);
  std::copy(flat.begin(), flat.end(), out.mutable_data());
  return out;
}

// Seconds of this thread's CPU time.
double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

void bind_envs(pyb::module_& m) {
  // The C++ floors for python/bench_env.py: the same stepping without Python, timed on the
  // per-thread CPU clock in the same process.
  m.def(
      "_time_vector_env",
      [](const ModelPtr& model, std::size_t n, std::size_t steps) {
        VectorEnv env(*model, n, 1);
        std::vector<std::int64_t> actions(n, 0);
        std::vector<double> rewards(n);
        std::vector<std::uint8_t> truncated(n);
        pyb::gil_scoped_release release;
        const double start = thread_cpu_seconds();
        for (std::size_t i = 0; i < steps; ++i) env.step(actions, rewards, truncated);
        return (thread_cpu_seconds() - start) / static_cast<double>(steps * n);
      },
      pyb::arg("model"), pyb::arg("num_envs"), pyb::arg("steps"),
      "CPU seconds per environment step of the C++ VectorEnv alone.");
  m.def(
      "_time_env",
      [](const ModelPtr& model, std::size_t steps) {
        Env env(*model, 1);
        pyb::gil_scoped_release release;
        double sink = 0;
        const double start = thread_cpu_seconds();
        for (std::size_t i = 0; i < steps; ++i) sink += env.step(0);
        const double per = (thread_cpu_seconds() - start) / static_cast<double>(steps);
        return sink == 12345.6789 ? 0.0 : per;
      },
      pyb::arg("model"), pyb::arg("steps"), "CPU seconds per step of the C++ Env alone.");

  pyb::class_<EnvCore>(m, "_EnvCore")
      .def(pyb::init([](const ModelPtr& model, std::uint64_t seed, std::uint64_t horizon) {
             return new EnvCore{model, Env(*model, seed, horizon)};
           }),
           pyb::arg("model"), pyb::arg("seed"), pyb::arg("horizon"))
      .def(
          "reset",
          [](EnvCore& e, const pyb::object& seed, const pyb::object& init) {
            std::vector<double> s;
            if (!init.is_none()) s = to_state(init, *e.model, "options['init']");
            e.env.reset(seed.is_none() ? std::nullopt
                                       : std::optional<std::uint64_t>(seed.cast<std::uint64_t>()),
                        s);
            return state_array(*e.model, e.env.state());
          },
          pyb::arg("seed") = pyb::none(), pyb::arg("init") = pyb::none())
      .def("step",
           [](EnvCore& e, std::int64_t action) {
             if (action < 0) {
               throw Error("action", std::to_string(action),
                           "an action in [0, " + std::to_string(e.model->num_actions()) + ")");
             }
             const double reward = e.env.step(static_cast<std::size_t>(action));
             // The class each server worked on (-1: idle), for queueing models.
             pyb::tuple served;
             if (const QueueingModel* q = e.model->queueing()) {
               served = pyb::tuple(q->num_servers());
               for (std::size_t s = 0; s < q->num_servers(); ++s) {
                 served[s] = q->served_class(static_cast<std::size_t>(action), s);
               }
             }
             return pyb::make_tuple(state_array(*e.model, e.env.state()), reward, e.env.truncated(),
                                    served);
           })
      .def_property_readonly("t", [](const EnvCore& e) { return e.env.t(); });

  pyb::class_<VectorEnvCore>(m, "_VectorEnvCore")
      .def(pyb::init(
               [](const ModelPtr& model, std::size_t n, std::uint64_t seed, std::uint64_t horizon) {
                 return new VectorEnvCore{model, VectorEnv(*model, n, seed, horizon)};
               }),
           pyb::arg("model"), pyb::arg("num_envs"), pyb::arg("seed"), pyb::arg("horizon"))
      .def(
          "reset",
          [](VectorEnvCore& e, const pyb::object& seed) {
            e.env.reset(seed.is_none() ? std::nullopt
                                       : std::optional<std::uint64_t>(seed.cast<std::uint64_t>()));
            return observations(*e.model, e.env.states(), e.env.num_envs());
          },
          pyb::arg("seed") = pyb::none())
      .def("step", [](VectorEnvCore& e, const pyb::object& actions) {
        const std::size_t n = e.env.num_envs();
        auto a = pyb::array_t<std::int64_t, pyb::array::c_style | pyb::array::forcecast>::ensure(
            actions);
        if (!a || a.ndim() != 1 || static_cast<std::size_t>(a.size()) != n) {
          throw Error("actions", std::string(pyb::str(actions.get_type().attr("__name__"))),
                      "an integer array of shape (" + std::to_string(n) + ",)");
        }
        pyb::array_t<double> rewards(static_cast<pyb::ssize_t>(n));
        pyb::array_t<bool> truncated(static_cast<pyb::ssize_t>(n));
        std::vector<std::uint8_t> flags(n);
        {
          pyb::gil_scoped_release release;
          e.env.step(std::span<const std::int64_t>(a.data(), n),
                     std::span<double>(rewards.mutable_data(), n), flags);
        }
        std::copy(flags.begin(), flags.end(), truncated.mutable_data());
        return pyb::make_tuple(observations(*e.model, e.env.states(), n), rewards, truncated);
      });
}

}  // namespace stablerl::py
