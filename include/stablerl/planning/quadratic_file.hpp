#pragma once
// A trained quadratic policy as a file, so that a planner trained once runs again without
// training: the model it was trained for (its full spec, which a loader compares), the
// coefficients of h, the outside h and its level, how it acts (work-conserving, greedy
// method) and how it was trained. TOML, written atomically; read back as untrusted input.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "stablerl/core/model.hpp"
#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/quadratic_policy.hpp"

namespace stablerl {

/// What a policy file holds.
struct QuadraticPolicyFile {
  std::string model;       ///< the model's full spec, format_component_spec(name, params)
  std::string trained_by;  ///< the policy spec that produced it (with its recorded figures)
  QuadraticValue h;
  std::optional<OutsideValue> outside;
  bool work_conserving = false;
  GreedyMethod method = GreedyMethod::kAuto;
};

/// Whether a policy of this registry name has an h to save (quadratic, policy-search, planner).
bool saves_quadratic_policy(std::string_view policy_name);

/// The file of `policy` (a quadratic, policy-search or planner policy) acting on `model`;
/// throws stablerl::Error naming `field` for any other policy.
QuadraticPolicyFile quadratic_policy_file(const Model& model, const Policy& policy,
                                          const std::string& field);

/// Writes `file` to `path` atomically; errors name `field`.
void save_quadratic_policy(const std::filesystem::path& path, const QuadraticPolicyFile& file,
                           const std::string& field);

/// Reads a policy file for `model`: refuses (stablerl::Error naming `field`) a file that is
/// not one, is larger than 64 MiB, or was trained for another model, naming both models.
QuadraticPolicyFile load_quadratic_policy(const std::filesystem::path& path, const Model& model,
                                          const std::string& field);

}  // namespace stablerl
