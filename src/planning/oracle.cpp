#include "stablerl/planning/oracle.hpp"

#include <fmt/format.h>

#include <cmath>

#include "stablerl/core/error.hpp"

#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl {

ParamDef width_param() {
  return ParamDef("C", ParamType::kInt)
      .def(SparseSamplingConfig{}.width)
      .at_least(1)
      .doc("samples per (node, action) of the oracle");
}

ParamDef depth_param() {
  return ParamDef("H", ParamType::kInt)
      .def(SparseSamplingConfig{}.depth)
      .at_least(1)
      .doc("look-ahead depth of the oracle");
}

ParamDef gamma_param() {
  return ParamDef("gamma", ParamType::kDouble)
      .def(SparseSamplingConfig{}.gamma)
      .open_range(0, 1)
      .doc("discount factor in (0, 1)");
}

ParamDef draw_leaves_param() {
  return ParamDef("draw_leaves", ParamType::kBool)
      .def(false)
      .doc("draw the oracle's unused last level too (the paper's sample count)");
}

ParamDef eps_param() {
  return ParamDef("eps", ParamType::kDouble)
      .def(GridOracleConfig{}.eps)
      .range(0, INFINITY, true, true)
      .doc("grid spacing of the epsilon-grid oracle (1: exact on integer states)");
}

ParamDef reuse_across_steps_param() {
  return ParamDef("reuse_across_steps", ParamType::kBool)
      .def(false)
      .doc("grid oracle: keep stored samples between decisions (beyond the paper)");
}

void Oracle::check_samples(std::uint64_t drawn) const {
  if (static_cast<double>(drawn) > sample_limit_) {
    throw Error("budget", format_double(sample_limit_),
                fmt::format("at least the {} samples this {} oracle call has drawn so far (the "
                            "estimate before the run was below the budget); raise the budget or "
                            "lower C or H",
                            drawn, kind()));
  }
}

ParamMap Oracle::with_leaf_params(ParamMap own, const LeafValue* leaf) const {
  for (const auto& [k, v] : recorded_) own.emplace(k, v);
  if (leaf) {
    for (const auto& [k, v] : leaf->params()) own[k] = v;
  } else {
    own["leaf"] = "zero";
  }
  return own;
}

void validate_oracle_shape(std::int64_t width, std::int64_t depth, double gamma) {
  static const ParamDef c = width_param(), h = depth_param(), g = gamma_param();
  c.check(width);
  h.check(depth);
  g.check(gamma);
}

}  // namespace stablerl
