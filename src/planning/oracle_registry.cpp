#include "stablerl/planning/oracle_registry.hpp"

#include <fmt/format.h>

#include <cmath>
#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl {
namespace {

ParamDef crn_param() {
  return ParamDef("crn", ParamType::kBool)
      .def(false)
      .doc(
          "common random numbers: every action at a node uses the same uniforms (lower-variance "
          "Q differences)");
}

ParamDef parallel_param() {
  return ParamDef("parallel", ParamType::kBool)
      .def(false)
      .doc(
          "both cores inside one decision: the vanilla oracle's root subtrees, the grid oracle's "
          "draws per level, run as parallel tasks on keyed streams (the same result for any "
          "thread count, another use of the stream than without)");
}

ParamDef counts_param() {
  return ParamDef("counts", ParamType::kBool)
      .def(false)
      .doc(
          "draw each (state, action)'s C samples as outcome counts over the model's explicit "
          "transitions (same distribution; cheaper where C exceeds the outcomes of a (state, "
          "action), slower where it does not)");
}

ParamDef one_uniform_param() {
  return ParamDef("one_uniform", ParamType::kBool)
      .def(false)
      .doc(
          "draw each sample with one uniform through the inverse CDF of the model's explicit "
          "transitions (same distribution, another use of the stream; one generator output per "
          "sample where two_queue's own draws take three); not with counts");
}

// The leaf and crn parameters every oracle takes, after its own.
ParamSchema with_leaf(ParamSchema own) {
  own.add(crn_param());
  own.extend(leaf_params());
  return own;
}

bool has_leaf(const Params& p) {
  return p.text("leaf") != "zero";
}

// The leaf settings as given, recorded by the oracle whatever its leaf.
ParamMap leaf_texts(const Params& p) {
  ParamMap m;
  for (const char* key : {"rollout_policy", "rollout_steps", "rollout_count"}) {
    m[key] = p.texts().at(key);
  }
  return m;
}

// Model samples one leaf value draws, from the parameters alone.
double leaf_samples(const Params& p) {
  if (p.text("leaf") != "rollout") return 0.0;
  return static_cast<double>(p.integer("rollout_steps")) *
         static_cast<double>(p.integer("rollout_count"));
}

}  // namespace

std::unique_ptr<Oracle> OracleRegistry::create(const Model& model, const ComponentSpec& spec,
                                               const FieldNamer& namer, double budget,
                                               double memory) const {
  if (!spec.positional.empty()) {
    throw Error("oracle", spec.name + ":" + spec.positional, "an oracle name or name(key=value)");
  }
  if (!(budget > 0)) throw Error("budget", format_double(budget), "a number of samples > 0");
  if (!(memory > 0)) throw Error("memory", format_double(memory), "a number of bytes > 0");
  const OracleEntry& e = entry(spec.name);
  const Params p = e.params.resolve(spec.params, "oracle " + spec.name, namer);
  // The guards read the parameters alone, so a huge tree is refused before it is allocated.
  if (e.cost) {
    const double samples = e.cost(model, p);
    if (samples > budget) {
      throw Error("budget", format_double(budget),
                  fmt::format("at least the {:.3g} samples one call of oracle {} on {} would "
                              "draw; lower C or H, or raise the budget",
                              samples, spec.name, model.name()));
    }
  }
  if (e.memory) check_memory("memory", e.memory(model, p), memory, "oracle " + spec.name);
  auto oracle = e.make(model, p);
  if (std::isfinite(budget)) oracle->set_sample_limit(budget);
  if (std::isfinite(memory)) oracle->set_memory_limit(memory);
  return oracle;
}

void register_builtin_oracles(OracleRegistry& registry) {
  registry.add(
      {"vanilla",
       "Sparse Sampling Monte Carlo oracle (Section 3.1): C samples per action at every node "
       "to depth H, no stored tree",
       with_leaf({width_param(), depth_param(), gamma_param(), draw_leaves_param(), counts_param(),
                  one_uniform_param(), parallel_param()}),
       [](const Model& model, const Params& p) -> std::unique_ptr<Oracle> {
         SparseSamplingConfig c{p.integer("C"), p.integer("H"), p.real("gamma"),
                                p.flag("draw_leaves")};
         c.leaf = make_leaf(model, p, c.gamma);
         c.crn = p.flag("crn");
         c.counts = p.flag("counts");
         c.one_uniform = p.flag("one_uniform");
         c.parallel = p.flag("parallel");
         auto o = std::make_unique<SparseSamplingOracle>(model, c);
         o->set_recorded_params(leaf_texts(p));
         return o;
       },
       [](const Model& model, const Params& p) {
         return SparseSamplingOracle::sample_count(model, p.integer("C"), p.integer("H"),
                                                   p.flag("draw_leaves"), has_leaf(p),
                                                   leaf_samples(p));
       },
       [](const Model& model, const Params& p) {
         return SparseSamplingOracle::memory_bound(model, p.integer("C"), p.integer("H"),
                                                   p.flag("counts"), p.flag("parallel"),
                                                   p.flag("one_uniform"));
       }});
  registry.add(
      {"grid",
       "epsilon-grid oracle (Section 3.2): states snapped to eps Z^d, C samples per (grid "
       "state, action) drawn once and reused",
       with_leaf({width_param(), depth_param(), gamma_param(), eps_param(), draw_leaves_param(),
                  reuse_across_steps_param(), counts_param(), parallel_param()}),
       [](const Model& model, const Params& p) -> std::unique_ptr<Oracle> {
         GridOracleConfig c;
         c.width = p.integer("C");
         c.depth = p.integer("H");
         c.gamma = p.real("gamma");
         c.eps = p.real("eps");
         c.draw_leaves = p.flag("draw_leaves");
         c.reuse_across_steps = p.flag("reuse_across_steps");
         c.leaf = make_leaf(model, p, c.gamma);
         c.crn = p.flag("crn");
         c.counts = p.flag("counts");
         c.parallel = p.flag("parallel");
         auto o = std::make_unique<GridOracle>(model, c);
         o->set_recorded_params(leaf_texts(p));
         return o;
       },
       [](const Model& model, const Params& p) {
         return GridOracle::sample_bound(model, p.integer("C"), p.integer("H"), p.real("eps"),
                                         p.flag("draw_leaves"), has_leaf(p), leaf_samples(p));
       },
       [](const Model& model, const Params& p) {
         return GridOracle::memory_bound(model, p.integer("C"), p.integer("H"), p.real("eps"),
                                         p.flag("draw_leaves") || has_leaf(p),
                                         GridOracleConfig{}.max_nodes, p.flag("counts"),
                                         p.flag("parallel"));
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
