// libFuzzer target for the TOML network parser: any input must either parse into a spec that
// validates and round-trips through to_toml() (any failure there traps), or be refused with
// stablerl::Error. Anything else (a crash, another exception, a sanitizer report) is a bug.

#include <cstddef>
#include <cstdint>
#include <string>

#include "stablerl/core/error.hpp"
#include "stablerl/models/network_spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  stablerl::NetworkSpec spec;
  try {
    spec = stablerl::parse_network_toml(text, "fuzz.toml");
  } catch (const stablerl::Error&) {
    return 0;  // refused with a message: fine
  }
  // An accepted spec must write back to TOML that reads back to the same spec: any error here,
  // not only a difference, is a bug.
  try {
    const std::string written = spec.to_toml();
    const stablerl::NetworkSpec again = stablerl::parse_network_toml(written, "round-trip.toml");
    if (again.to_toml() != written) __builtin_trap();
    (void)stablerl::traffic_equations(spec);
  } catch (...) {
    __builtin_trap();
  }
  return 0;
}
