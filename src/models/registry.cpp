#include "stablerl/models/registry.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/random_walk.hpp"
#include "stablerl/models/single_server.hpp"
#include "stablerl/models/workload.hpp"

namespace stablerl {

std::unique_ptr<Model> ModelRegistry::create(const std::string& name, const ParamMap& overrides,
                                             const FieldNamer& namer) const {
  const ModelEntry& e = entry(name);
  return e.make(e.params.resolve(overrides, "model " + name, namer));
}

std::unique_ptr<Model> ModelRegistry::create(const ComponentSpec& spec,
                                             const FieldNamer& namer) const {
  if (!spec.positional.empty()) {
    throw Error("model", spec.name + ":" + spec.positional,
                "a model name or name(key=value, ...); models take no positional argument");
  }
  return create(spec.name, spec.params, namer);
}

namespace {

SingleServerParams single_server_params(const Params& m) {
  SingleServerParams p;
  p.lambda = m.list("lambda");
  p.mu = m.list("mu");
  p.cost = m.list_or("cost", {});
  p.reward = parse_reward_kind("reward", m.text("reward"));
  p.slot_order = parse_slot_order("slot_order", m.text("slot_order"));
  p.init = m.list_or("init", {});
  p.buffer = m.integer("buffer");
  if (m.has("load")) {
    // Scale lambda so that sum_k lambda_k / mu_k is the given load.
    double rho = 0;
    for (std::size_t k = 0; k < p.lambda.size() && k < p.mu.size(); ++k)
      rho += p.lambda[k] / p.mu[k];
    const double f = m.real("load") / rho;
    for (double& l : p.lambda) {
      l *= f;
      if (l > 1) {
        throw Error("load", m.texts().at("load"),
                    "a load whose arrival probabilities stay at most 1 per slot");
      }
    }
  }
  return p;
}

void register_single_server(ModelRegistry& registry) {
  registry.add({"two_queue",
                "the paper's example: two queues, one server, Bernoulli arrivals and services",
                SingleServer::schema(SingleServerParams{}), [](const Params& m) {
                  SingleServerParams p = single_server_params(m);
                  if (p.lambda.size() != 2) {
                    throw Error("lambda", m.texts().at("lambda"),
                                "exactly 2 rates for two_queue (use single_server for K queues)");
                  }
                  return std::make_unique<SingleServer>(std::move(p), "two_queue");
                }});
  SingleServerParams three;
  three.lambda = {0.25, 0.25, 0.25};
  three.mu = {0.9, 0.9, 0.9};
  registry.add({"single_server", "K queues sharing one server (K = the number of rates given)",
                SingleServer::schema(three), [](const Params& m) {
                  return std::make_unique<SingleServer>(single_server_params(m), "single_server");
                }});
}

// Multiplies every external arrival rate by one factor so that the largest station load is
// `load`. Classes several servers share are not in the station loads (traffic_equations).
void scale_to_load(NetworkSpec& spec, double load) {
  const TrafficReport t = traffic_equations(spec);
  double top = 0;
  for (double l : t.load) top = std::max(top, l);
  if (!(top > 0)) {
    throw Error("load", format_double(load),
                "no load target for this network: no station has dedicated classes with work");
  }
  const double f = load / top;
  for (auto& c : spec.classes) c.lambda *= f;
  if (spec.time == TimeModel::kSlotted) {
    for (const auto& c : spec.classes) {
      if (c.lambda > 1) {
        throw Error("load", format_double(load),
                    fmt::format("a load whose arrival probabilities stay at most 1 per slot (class "
                                "{} would need {})",
                                c.name, format_double(c.lambda)));
      }
    }
  }
}

void register_networks(ModelRegistry& registry) {
  // "network" loads any spec (a built-in name or a TOML file); every built-in whose name no
  // dedicated model has taken is also registered under its own name.
  auto network_factory = [](const std::string& registry_name) {
    return [registry_name](const Params& m) -> std::unique_ptr<Model> {
      if (registry_name == "network" && !m.has("spec")) {
        throw Error("spec", "", "a built-in network name or a TOML file, e.g. spec=lu_kumar");
      }
      NetworkSpec spec = load_network(registry_name == "network" ? m.text("spec") : registry_name);
      if (m.has("reward")) spec.reward = parse_reward_kind("reward", m.text("reward"));
      if (m.has("load")) scale_to_load(spec, m.real("load"));
      if (m.has("init")) {
        const std::vector<double>& init = m.list("init");
        if (init.size() != spec.num_classes()) {
          throw Error("init", m.texts().at("init"),
                      fmt::format("{} queue lengths", spec.num_classes()));
        }
        for (std::size_t k = 0; k < init.size(); ++k) spec.classes[k].init = init[k];
      }
      ParamMap params = m.texts();
      params["reward"] = to_string(spec.reward);
      std::vector<double> init;
      for (const auto& c : spec.classes) init.push_back(c.init);
      params["init"] = format_double_list(init);
      const std::int64_t buffer = m.integer("buffer");
      return std::make_unique<Network>(std::move(spec), registry_name, std::move(params), buffer);
    };
  };
  const ParamSchema network_params{
      reward_param(""), init_param(true, "(jobs per class; default: the spec's)"), buffer_param(),
      ParamDef("load", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("scale every arrival rate so that the largest station load (traffic equations) "
               "is this (default: the spec's rates)")};
  ParamSchema any_params{ParamDef("spec", ParamType::kString)
                             .derived()
                             .doc("a built-in network name or a TOML file path (required)")};
  any_params.extend(network_params);
  registry.add({"network", "a multiclass queueing network from networks/*.toml or a TOML file",
                any_params, network_factory("network")});
  for (const std::string& name : builtin_network_names()) {
    if (registry.find(name)) continue;
    registry.add({name, "built-in network " + name + " (networks/" + name + ".toml)",
                  network_params, network_factory(name)});
  }
}

}  // namespace

void register_builtin_models(ModelRegistry& registry) {
  register_single_server(registry);
  registry.add({"random_walk", "controlled reflected random walk on the nonnegative integers",
                RandomWalk::schema(), [](const Params& m) {
                  RandomWalkParams p;
                  p.p = m.real("p");
                  p.noise = m.real("noise");
                  p.init = m.real("init");
                  return std::make_unique<RandomWalk>(p);
                }});
  registry.add({"workload", "continuous work queues, one server of rate 1, uniform work arrivals",
                Workload::schema(), [](const Params& m) {
                  WorkloadParams p;
                  p.mean = m.list("mean");
                  p.cost = m.list_or("cost", {});
                  p.reward = parse_reward_kind("reward", m.text("reward"));
                  p.init = m.list_or("init", {});
                  return std::make_unique<Workload>(std::move(p));
                }});
  register_networks(registry);
}

ModelRegistry& model_registry() {
  static ModelRegistry registry = [] {
    ModelRegistry r;
    register_builtin_models(r);
    return r;
  }();
  return registry;
}

const ModelRegistry& builtin_models() {
  return model_registry();
}

}  // namespace stablerl
