// stablerl::Error as the Python exception stablerl.Error, a ValueError subclass with the
// field, value and allowed attributes; a failed allocation as MemoryError.

#include "bindings.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl::py {

void bind_errors(pyb::module_& m) {
  static pyb::exception<Error> error(m, "Error", PyExc_ValueError);
  error.doc() =
      "Bad input: names the field, the value given and what is allowed (attributes field, "
      "value, allowed).";
  pyb::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      pyb::object instance = pyb::reinterpret_borrow<pyb::object>(error.ptr())(e.what());
      instance.attr("field") = e.field();
      instance.attr("value") = e.value();
      instance.attr("allowed") = e.allowed();
      PyErr_SetObject(error.ptr(), instance.ptr());
    }
  });
}

}  // namespace stablerl::py
