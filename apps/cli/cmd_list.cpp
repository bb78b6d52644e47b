// `stablerl list [models|policies|oracles|networks|run]`: every registered component with its
// typed parameters (type, default, allowed values, help), printed from the registries
// themselves, so the list cannot drift from what the library accepts.

#include <fmt/format.h>

#include <iostream>

#include "cli_common.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/models/network_spec.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl::cli {
namespace {

struct ListArgs {
  std::string what = "all";
};

void print_params(const ParamSchema& schema) {
  for (const auto& d : schema.defs()) {
    const std::string def = d.default_text() ? *d.default_text() : "(derived)";
    std::cout << fmt::format("    {:<18} {:<10} default {:<16} {}; allowed: {}\n", d.name(),
                             d.type_name().size() > 10 ? "CHOICE" : d.type_name(), def, d.help(),
                             d.allowed());
  }
}

template <class Entries>
void print_entries(const std::string& title, const Entries& entries) {
  std::cout << title << "\n";
  for (const auto& e : entries) {
    std::cout << fmt::format("  {}  {}\n", e.name, e.description);
    print_params(e.params);
  }
}

int execute(const ListArgs& a) {
  const bool all = a.what == "all";
  if (all || a.what == "models")
    print_entries("models (--model NAME or NAME(key=value,...))", builtin_models().entries());
  if (all || a.what == "policies")
    print_entries("policies (--policy NAME or NAME(key=value,...))", builtin_policies().entries());
  if (all || a.what == "oracles")
    print_entries("oracles (inside the planners)", builtin_oracles().entries());
  if (all || a.what == "run") {
    std::cout << "run parameters\n";
    print_params(run_schema());
  }
  if (all || a.what == "networks") {
    std::cout << "networks (networks/*.toml, compiled in)\n";
    for (const auto& n : builtin_network_names()) std::cout << "  " << n << "\n";
  }
  return 0;
}

}  // namespace

Runner add_list_command(CLI::App& app) {
  auto args = std::make_shared<ListArgs>();
  CLI::App* cmd =
      app.add_subcommand("list", "the registered models, policies, oracles and networks");
  cmd->add_option("what", args->what, "models, policies, oracles, networks, run or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"all", "models", "policies", "oracles", "networks", "run"}));
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
