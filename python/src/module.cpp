// stablerl._core: the compiled half of the Python package (python/stablerl/__init__.py is the
// other). Conversions shared by the binding files live here.

#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/version.hpp"

namespace stablerl::py {

ParamMap to_param_map(const pyb::object& params, const std::string& what) {
  ParamMap out;
  if (params.is_none()) return out;
  if (!pyb::isinstance<pyb::dict>(params)) {
    throw Error(what, std::string(pyb::str(params.get_type().attr("__name__"))),
                "a dict of parameter names to values");
  }
  for (const auto& [k, v] : params.cast<pyb::dict>()) {
    const std::string key = pyb::str(k);
    if (pyb::isinstance<pyb::bool_>(v)) {
      out[key] = v.cast<bool>() ? "true" : "false";
    } else if (pyb::isinstance<pyb::int_>(v)) {
      out[key] = std::string(pyb::str(v));
    } else if (pyb::isinstance<pyb::float_>(v)) {
      out[key] = format_double(v.cast<double>());
    } else if (pyb::isinstance<pyb::str>(v)) {
      out[key] = v.cast<std::string>();
    } else if (pyb::isinstance<pyb::sequence>(v) || pyb::isinstance<pyb::array>(v)) {
      std::string text;
      for (const auto& item : v) {
        if (!text.empty()) text += ',';
        if (pyb::isinstance<pyb::int_>(item) && !pyb::isinstance<pyb::bool_>(item)) {
          text += std::string(pyb::str(item));
        } else {
          text += format_double(pyb::cast<double>(item));
        }
      }
      out[key] = text;
    } else {
      throw Error(what + " " + key, std::string(pyb::str(v)),
                  "a str, int, float, bool or a sequence of numbers");
    }
  }
  return out;
}

std::vector<double> to_state(const pyb::object& state, const Model& model, const char* what) {
  std::vector<double> s;
  try {
    auto arr = pyb::array_t<double, pyb::array::c_style | pyb::array::forcecast>::ensure(state);
    if (!arr || arr.ndim() != 1) throw pyb::cast_error();
    s.assign(arr.data(), arr.data() + arr.size());
  } catch (const pyb::error_already_set&) {
    throw Error(what, std::string(pyb::str(state)), "a 1-D sequence of numbers");
  } catch (const pyb::cast_error&) {
    throw Error(what, std::string(pyb::str(state)), "a 1-D sequence of numbers");
  }
  check_initial_state(model, s, what);
  return s;
}

pyb::array state_array(const Model& model, State s) {
  if (model.integer_states()) {
    pyb::array_t<std::int64_t> out(static_cast<pyb::ssize_t>(s.size()));
    auto* p = out.mutable_data();
    for (std::size_t i = 0; i < s.size(); ++i) p[i] = static_cast<std::int64_t>(s[i]);
    return out;
  }
  pyb::array_t<double> out(static_cast<pyb::ssize_t>(s.size()));
  std::copy(s.begin(), s.end(), out.mutable_data());
  return out;
}

}  // namespace stablerl::py

PYBIND11_MODULE(_core, m) {
  m.doc() = "stablerl's C++ core: models, policies, oracles, environments and runs.";
  m.attr("__version__") = stablerl::version();
  stablerl::py::bind_errors(m);
  stablerl::py::bind_models(m);
  stablerl::py::bind_policies(m);
  stablerl::py::bind_envs(m);
  stablerl::py::bind_runs(m);
}
