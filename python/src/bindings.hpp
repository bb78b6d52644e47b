#pragma once
// Shared pieces of the pybind11 module `stablerl._core`: how models and policies are held, and
// the conversions every binding file uses. The module is a thin caller of the library: every
// check and default lives in the C++ registries, and every stablerl::Error surfaces as the
// Python exception stablerl.Error (a ValueError) carrying field, value and allowed.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl::py {

namespace pyb = pybind11;

/// A model as Python holds it: shared, since policies, oracles and environments keep it alive.
using ModelPtr = std::shared_ptr<Model>;

/// A policy together with the model it refers to (the policy holds a reference into it).
struct PolicyHandle {
  ModelPtr model;
  std::shared_ptr<Policy> policy;
};

/// A dict of parameters (values: str, int, float, bool, or a sequence of numbers) as the
/// registries' text map; `lambda` and other Python keywords can be keys. Errors name `what`.
ParamMap to_param_map(const pyb::object& params, const std::string& what);

/// A 1-D state from any sequence or array, checked against the model's dimension.
std::vector<double> to_state(const pyb::object& state, const Model& model, const char* what);

/// A state as the numpy array users see: int64 for job counts, float64 otherwise.
pyb::array state_array(const Model& model, State s);

void bind_errors(pyb::module_& m);
void bind_models(pyb::module_& m);
void bind_policies(pyb::module_& m);
void bind_envs(pyb::module_& m);
void bind_runs(pyb::module_& m);

}  // namespace stablerl::py
