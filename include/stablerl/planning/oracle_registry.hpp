#pragma once
// Monte Carlo oracles by name ("vanilla", "grid"), with typed parameters, so that planners,
// the Python module and a user's own code build them the same way. Each entry also estimates
// the samples one call draws from the parameters alone, so the cost guard can refuse a run
// before anything is allocated.

#include <functional>
#include <limits>
#include <memory>
#include <string>

#include "stablerl/core/param_spec.hpp"
#include "stablerl/planning/oracle.hpp"

namespace stablerl {

/// A registered oracle.
struct OracleEntry {
  std::string name;
  std::string description;
  ParamSchema params;
  std::function<std::unique_ptr<Oracle>(const Model&, const Params&)> make;
  /// An upper bound on the samples one call draws at these parameters (+inf if unknown).
  std::function<double(const Model&, const Params&)> cost;
  /// An upper bound on the bytes one oracle holds at these parameters.
  std::function<double(const Model&, const Params&)> memory;
};

/// The name -> oracle table.
class OracleRegistry {
 public:
  OracleRegistry() : table_("oracle") {}
  void add(OracleEntry entry) { table_.add(std::move(entry)); }
  /// Builds the oracle `spec` (e.g. "grid(C=50,H=30)") for `model`, which must outlive it.
  /// Before anything is built, refuses (stablerl::Error) an oracle whose samples per call
  /// exceed `budget` (naming budget) or whose bytes exceed `memory` (naming memory); the built
  /// oracle stops a call at `budget` samples as well.
  std::unique_ptr<Oracle> create(const Model& model, const ComponentSpec& spec,
                                 const FieldNamer& namer = {},
                                 double budget = std::numeric_limits<double>::infinity(),
                                 double memory = std::numeric_limits<double>::infinity()) const;
  const OracleEntry& entry(const std::string& name) const { return table_.entry(name); }
  std::vector<std::string> names() const { return table_.names(); }
  const std::vector<OracleEntry>& entries() const { return table_.entries(); }

 private:
  NamedTable<OracleEntry> table_;
};

/// Registers vanilla (Section 3.1) and grid (Section 3.2).
void register_builtin_oracles(OracleRegistry& registry);
const OracleRegistry& builtin_oracles();

}  // namespace stablerl
