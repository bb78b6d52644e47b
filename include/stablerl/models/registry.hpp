#pragma once
// Models are created by name with typed parameters and defaults, in the spirit of OpenSpiel's
// LoadGame("name(k=v,...)"). Each entry's ParamSchema is the only source of its defaults and
// ranges. Registration is explicit (register_builtin_models), never through static
// initialisers, which a static library can silently drop.
//
// Adding a model: write the Model subclass in its own file, then one registry.add({...}) call
// with its schema and factory (examples/custom_model.cpp shows it end to end).

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl {

/// A registered model: its name, typed parameters and factory.
struct ModelEntry {
  std::string name;
  std::string description;
  ParamSchema params;
  /// Builds the model from resolved parameters (defaults filled in, ranges checked).
  std::function<std::unique_ptr<Model>(const Params&)> make;
};

/// A name -> model factory table.
class ModelRegistry {
 public:
  ModelRegistry() : table_("model") {}
  /// Adds an entry; throws if the name is taken.
  void add(ModelEntry entry) { table_.add(std::move(entry)); }
  /// Creates `name` with `overrides` on top of the defaults. Unknown names and parameters
  /// throw stablerl::Error listing what is allowed; errors name parameters by `namer`.
  std::unique_ptr<Model> create(const std::string& name, const ParamMap& overrides = {},
                                const FieldNamer& namer = {}) const;
  /// Creates a model from a spec string, e.g. "two_queue(lambda=[0.7,0.155])".
  std::unique_ptr<Model> create(const ComponentSpec& spec, const FieldNamer& namer = {}) const;
  const ModelEntry& entry(const std::string& name) const { return table_.entry(name); }
  const ModelEntry* find(const std::string& name) const { return table_.find(name); }
  std::vector<std::string> names() const { return table_.names(); }
  const std::vector<ModelEntry>& entries() const { return table_.entries(); }

 private:
  NamedTable<ModelEntry> table_;
};

/// Registers two_queue, single_server, random_walk, workload, network (any spec) and every
/// built-in network whose name is free (lu_kumar, criss_cross_bh, ...).
void register_builtin_models(ModelRegistry& registry);
/// The process-wide registry that runs, experiments and the CLI create models from: the
/// built-ins, plus whatever a program adds (add before running; it is not locked).
ModelRegistry& model_registry();
/// The same registry, read-only.
const ModelRegistry& builtin_models();

}  // namespace stablerl
