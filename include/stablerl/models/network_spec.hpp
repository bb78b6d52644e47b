#pragma once
// Multiclass queueing networks as data: classes (buffers) with external arrival rates, routing
// and holding costs; servers (stations) with a rate for each class they can serve. Parsed from
// TOML with errors that name the key and its line, written back as TOML, and analysed by the
// traffic equations.
//
//   name = "lu_kumar"
//   description = "..."
//   time = "slotted"            # or "uniformized"
//   slot_order = "service-first"  # slotted only: or "arrivals-first"
//   reward = "bounded"          # or "linear"
//   uniformization = 0.0        # uniformized only: B; 0 = sum of all rates
//   [[class]]                   # class k is the k-th table, 1-based
//   name = "k1"                 # optional, default "k<k>"
//   lambda = 0.3                # external arrival rate (default 0)
//   next = 2                    # after service: class 2; 0 = exit (default); or instead
//   route = [0, 0.5, 0.5, 0]    # a probability row over the classes, the rest exits
//   cost = 1.0                  # holding cost c_k > 0 (default 1)
//   init = 0                    # initial jobs (default 0)
//   [[server]]
//   name = "s1"                 # optional, default "s<s>"
//   mu = [0.9, 0, 0, 0.5]       # rate for each class; 0 = cannot serve it
//   exclusive = [[1, 3], [2, 4]]  # top level, optional: at most one class of each group is
//                                 # served per step (a switch's outputs)

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "stablerl/models/queue_params.hpp"

namespace stablerl {

enum class TimeModel { kSlotted, kUniformized };

struct NetworkClass {
  std::string name;
  double lambda = 0;
  std::vector<double> route;  ///< size K: probability of joining each class after service
  double cost = 1;
  double init = 0;
};

struct NetworkServer {
  std::string name;
  std::vector<double> mu;  ///< size K
};

/// A network; validate() checks every constraint and names the offending key.
struct NetworkSpec {
  std::string name, description;
  TimeModel time = TimeModel::kSlotted;
  SlotOrder slot_order = SlotOrder::kServiceFirst;
  RewardKind reward = RewardKind::kBounded;
  double uniformization = 0;  ///< B; 0 = sum of all lambda and mu
  std::vector<NetworkClass> classes;
  std::vector<NetworkServer> servers;
  /// Groups of classes (0-based) of which at most one may be served per step, e.g. the virtual
  /// output queues sharing an output of a switch; actions that violate a group do not exist.
  std::vector<std::vector<std::size_t>> exclusive;

  /// Routing is a dense K x K matrix; larger networks are refused before it is allocated.
  static constexpr std::size_t kMaxClasses = 5000;

  std::size_t num_classes() const { return classes.size(); }
  std::size_t num_servers() const { return servers.size(); }
  /// B of uniformized time: `uniformization`, or the sum of every rate when it is 0.
  double event_rate() const;
  void validate() const;
  /// The spec as TOML that parse_network_toml reads back to an equal spec.
  std::string to_toml() const;
};

/// Parses a spec; `source` (a file name) prefixes error messages as "source:line: ...".
NetworkSpec parse_network_toml(std::string_view text, const std::string& source);
/// A built-in network by name, or a TOML file by path.
NetworkSpec load_network(const std::string& name_or_file);
/// Names of the built-in networks (networks/*.toml, compiled in).
std::vector<std::string> builtin_network_names();

/// The traffic equations a = lambda + R^T a and what they imply.
struct TrafficReport {
  std::vector<double> arrival;  ///< effective arrival rate a_k of each class
  /// Per server: sum of a_k / mu[s][k] over the classes only this server can serve.
  std::vector<double> load;
  /// Classes several servers can serve; their work is shared, so it is not in `load`.
  std::vector<std::size_t> flexible;
};
TrafficReport traffic_equations(const NetworkSpec& spec);

}  // namespace stablerl
