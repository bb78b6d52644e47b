#pragma once
// Reading a run folder back (plot, and any tool that post-processes runs). Every file read back
// is untrusted input: a malformed trajectory.csv, summary.json or diagnostics.json is a
// stablerl::Error naming the file and line (or JSON key), never a crash or an out-of-range write.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace stablerl {

/// The kept rows of a trajectory.csv, column by column.
struct TrajectoryTable {
  std::vector<std::string> columns;        ///< the header
  std::vector<std::size_t> queue_columns;  ///< indices of q1..qd
  std::size_t delta_column = 0;            ///< index of `delta`, or columns.size() if none
  std::vector<std::uint32_t> rep;          ///< per row
  std::vector<std::uint64_t> t;            ///< per row
  std::vector<double> l1;                  ///< per row: sum_k |q_k|
  std::vector<double> delta;               ///< per row when delta_column exists
  std::uint32_t reps = 0;                  ///< 1 + the largest rep
};

/// Parses trajectory.csv text; `source` names it in errors ("FILE:LINE: ..."). Replications
/// must be integers in [0, 2^31), steps nonnegative integers, queue lengths finite numbers.
TrajectoryTable parse_trajectory_csv(std::string_view text, const std::string& source);
/// Reads and parses a trajectory.csv file.
TrajectoryTable read_trajectory_csv(const std::filesystem::path& path);

/// Reads a JSON file; errors name the file.
nlohmann::json read_json_file(const std::filesystem::path& path);

/// The value at `path` ("policy.name", "simulation.reps") of a JSON document, checked for its
/// type; errors name `source` and the key.
std::string json_string(const nlohmann::json& doc, std::string_view path,
                        const std::string& source);
double json_number(const nlohmann::json& doc, std::string_view path, const std::string& source);
/// An array at `path` (empty if `optional` and absent).
const nlohmann::json& json_array(const nlohmann::json& doc, std::string_view path,
                                 const std::string& source);

}  // namespace stablerl
