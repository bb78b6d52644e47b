#pragma once
// Internal: the settings of a run as experiment and sweep files write them (TOML keys with
// their lines), and their sorting into run, model and policy parameters. Shared by
// experiment.cpp and sweep.cpp.

#include <toml++/toml.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>

#include "stablerl/eval/run.hpp"

namespace stablerl::detail {

/// A key's text value and where it was written.
struct Setting {
  std::string value;
  std::int64_t line = 0;
  bool from_defaults = false;  ///< from [defaults] / [base]: may go unused by a run
};
using Settings = std::map<std::string, Setting>;

/// "FILE:LINE".
std::string where(const std::filesystem::path& file, std::int64_t line);
/// '-' spelled '_', as the command line allows.
std::string normalised(std::string key);
/// A TOML value as the registries' text: strings, numbers, booleans, arrays of them.
std::string value_text(const std::filesystem::path& file, const std::string& key,
                       const toml::node& v);
/// Reads every key of `table` into `out` (later keys override), refusing out and quiet.
void read_settings(const std::filesystem::path& file, const toml::table& table, bool defaults,
                   Settings& out, const std::string& context);

/// A run built from settings: its spec, the keys some component took, their lines.
struct Classified {
  RunSpec spec;
  std::set<std::string> used;
  std::map<std::string, std::int64_t> lines;
  bool plot = false;
};

/// Sorts each key to the run, the model or the policy; a key nothing takes is an error
/// naming its line unless it came from defaults.
Classified classify(const std::filesystem::path& file, const std::string& run_name,
                    const Settings& settings);

}  // namespace stablerl::detail
