#include "stablerl/planning/oracle_registry.hpp"

#include "stablerl/core/error.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl {

std::unique_ptr<Oracle> OracleRegistry::create(const Model& model, const ComponentSpec& spec,
                                               const FieldNamer& namer) const {
  if (!spec.positional.empty()) {
    throw Error("oracle", spec.name + ":" + spec.positional, "an oracle name or name(key=value)");
  }
  const OracleEntry& e = entry(spec.name);
  return e.make(model, e.params.resolve(spec.params, "oracle " + spec.name, namer));
}

void register_builtin_oracles(OracleRegistry& registry) {
  registry.add(
      {"vanilla",
       "Sparse Sampling Monte Carlo oracle (Section 3.1): C samples per action at every node "
       "to depth H, no stored tree",
       ParamSchema{width_param(), depth_param(), gamma_param(), draw_leaves_param()},
       [](const Model& model, const Params& p) -> std::unique_ptr<Oracle> {
         return std::make_unique<SparseSamplingOracle>(
             model, SparseSamplingConfig{p.integer("C"), p.integer("H"), p.real("gamma"),
                                         p.flag("draw_leaves")});
       },
       [](const Model& model, const Params& p) {
         return SparseSamplingOracle::sample_count(model, p.integer("C"), p.integer("H"),
                                                   p.flag("draw_leaves"));
       },
       [](const Model& model, const Params& p) {
         // One C-sample buffer of states and rewards and |A| Q values per level.
         const double d = static_cast<double>(model.dim()),
                      a = static_cast<double>(model.num_actions());
         return static_cast<double>(p.integer("H")) *
                    (static_cast<double>(p.integer("C")) * (d + 1) + a) * 8 +
                1024;
       }});
  registry.add({"grid",
                "epsilon-grid oracle (Section 3.2): states snapped to eps Z^d, C samples per (grid "
                "state, action) drawn once and reused",
                ParamSchema{width_param(), depth_param(), gamma_param(), eps_param(),
                            draw_leaves_param(), reuse_across_steps_param()},
                [](const Model& model, const Params& p) -> std::unique_ptr<Oracle> {
                  GridOracleConfig c;
                  c.width = p.integer("C");
                  c.depth = p.integer("H");
                  c.gamma = p.real("gamma");
                  c.eps = p.real("eps");
                  c.draw_leaves = p.flag("draw_leaves");
                  c.reuse_across_steps = p.flag("reuse_across_steps");
                  return std::make_unique<GridOracle>(model, c);
                },
                [](const Model& model, const Params& p) {
                  return GridOracle::sample_bound(model, p.integer("C"), p.integer("H"),
                                                  p.real("eps"), p.flag("draw_leaves"));
                },
                [](const Model& model, const Params& p) {
                  return GridOracle::memory_bound(model, p.integer("C"), p.integer("H"),
                                                  p.real("eps"), p.flag("draw_leaves"),
                                                  GridOracleConfig{}.max_nodes);
                }});
}

const OracleRegistry& builtin_oracles() {
  static const OracleRegistry registry = [] {
    OracleRegistry r;
    register_builtin_oracles(r);
    return r;
  }();
  return registry;
}

}  // namespace stablerl
