#pragma once
// The files a run writes and the text it prints: summary.json (exact command, seed, every
// parameter, the theory's figures next to the practical ones, results), diagnostics.json (the
// stability report), trajectory.csv, and a few lines for a terminal.

#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "stablerl/eval/run.hpp"

namespace stablerl {

/// The theory block of summary.json.
nlohmann::json theory_json(const TheoryFigures& theory);
/// diagnostics.json: every figure of the stability report (NaN written as null).
nlohmann::json diagnostics_json(const StabilityReport& report);
/// summary.json of a finished (or interrupted) run.
nlohmann::json summary_json(const RunResult& run);

/// rep,t,q1..qd,action,reward,samples and the policy's step columns (delta,tau,C,H for the
/// adaptive planner): one row per kept step and replication.
void write_trajectory_csv(const std::filesystem::path& path, const Model& model,
                          const SimulationResult& result);

/// A few lines for a terminal.
std::string human_summary(const RunResult& run);

/// Diagnostics over the replications that simulated at least one step; nullopt when one of
/// them has fewer than 4 steps or none ran.
std::optional<StabilityReport> diagnose_result(const SimulationResult& result,
                                               const StabilityOptions& options = {});

}  // namespace stablerl
