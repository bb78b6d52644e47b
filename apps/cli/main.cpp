// stablerl: online control of systems with unbounded state space (Shah, Xie, Xu).
// Exit status: 0 success, 2 bad input (the message names the option), 1 internal failure,
// 130 (SIGINT) or 143 (SIGTERM) interrupted after writing partial results.

#include <iostream>
#include <new>
#include <stdexcept>

#include "cli_common.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/version.hpp"

int main(int argc, char** argv) {
  using namespace stablerl::cli;
  CLI::App app{"stablerl: stable reinforcement learning for systems with unbounded state space"};
  app.set_version_flag("--version", stablerl::version());
  app.require_subcommand(1);
  std::string command = command_line(argc, argv);
  Runner run = add_run_command(app, command);
  Runner theory = add_theory_command(app);
  Runner bench = add_bench_command(app);
  Runner plot = add_plot_command(app);
  Runner experiment = add_experiment_command(app);
  Runner network = add_network_command(app);
  Runner solve = add_solve_command(app);
  Runner list = add_list_command(app);
  Runner sweep = add_sweep_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11 2.1 uses its own exit codes (105, 106, ...); bad input is always 2 here. Our
    // validators' messages already name the option (entries too, "--lambda[2]: got ..."), so
    // CLI11's own "--lambda: " prefix is dropped where it would repeat it.
    std::string what = e.what();
    const auto colon = what.find(": ");
    if (colon != std::string::npos && what.compare(colon + 2, colon, what, 0, colon) == 0) {
      what = what.substr(colon + 2);
    }
    std::cerr << "error: " << what << "\n";
    return 2;
  }
  try {
    if (app.got_subcommand("run")) return run();
    if (app.got_subcommand("theory")) return theory();
    if (app.got_subcommand("bench")) return bench();
    if (app.got_subcommand("plot")) return plot();
    if (app.got_subcommand("experiment")) return experiment();
    if (app.got_subcommand("network")) return network();
    if (app.got_subcommand("solve")) return solve();
    if (app.got_subcommand("list")) return list();
    if (app.got_subcommand("sweep")) return sweep();
  } catch (const stablerl::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "error: memory: an allocation failed; lower the run's size (steps, reps, C, H, "
                 "cap) or free memory\n";
    return 2;
  } catch (const std::length_error& e) {
    std::cerr << "error: memory: a table would exceed the largest size this machine allows ("
              << e.what() << ")\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: internal failure: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
