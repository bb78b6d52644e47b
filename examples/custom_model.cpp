// What a user adds to stablerl: a model of their own, registered with one call and then run by
// name like any built-in, with the paper's planner and a baseline side by side.
//
// The model: one queue whose server runs slow or fast. Each slot a job arrives with probability
// lambda; a nonempty queue completes a job with probability mu_slow or mu_fast, depending on
// the action; the fast speed costs `speed_cost` per slot. The reward is the negated holding
// plus speed cost, -(q + speed_cost [fast]). A good policy runs fast only when the queue is
// long: the planner has to find that threshold, no rule is told.
//
//   custom_model [STEPS]

#include <cmath>
#include <cstdlib>
#include <iostream>

#include <stablerl/stablerl.hpp>

namespace {

using stablerl::ParamDef;
using stablerl::ParamType;

struct SpeedQueueParams {
  double lambda = 0.5, mu_slow = 0.55, mu_fast = 0.9, speed_cost = 3.0;
};

class SpeedQueue final : public stablerl::Model {
 public:
  explicit SpeedQueue(SpeedQueueParams p) : p_(p) {
    if (p_.mu_fast < p_.mu_slow) {
      throw stablerl::Error("mu_fast", stablerl::format_double(p_.mu_fast),
                            "a rate >= mu_slow (" + stablerl::format_double(p_.mu_slow) + ")");
    }
  }
  std::string name() const override { return "speed_queue"; }
  stablerl::ParamMap params() const override {
    return {{"lambda", stablerl::format_double(p_.lambda)},
            {"mu_slow", stablerl::format_double(p_.mu_slow)},
            {"mu_fast", stablerl::format_double(p_.mu_fast)},
            {"speed_cost", stablerl::format_double(p_.speed_cost)}};
  }
  std::size_t dim() const override { return 1; }
  std::size_t num_actions() const override { return 2; }
  std::string action_name(std::size_t a) const override { return a ? "fast" : "slow"; }
  stablerl::RewardBounds reward_bounds() const override { return {-INFINITY, 0.0}; }
  bool deterministic_reward() const override { return true; }
  bool integer_states() const override { return true; }
  std::optional<double> increment_bound() const override { return 1.0; }
  double reward(stablerl::State s, std::size_t a) const override {
    return -(s[0] + (a ? p_.speed_cost : 0.0));
  }
  // The generative model: n next states of (s, a), two uniforms each.
  void sample(stablerl::State s, std::size_t a, std::size_t n, stablerl::Rng& rng,
              std::span<double> next, std::span<double> rewards) const override {
    const double mu = a ? p_.mu_fast : p_.mu_slow;
    for (std::size_t i = 0; i < n; ++i) {
      double q = s[0];
      if (q > 0 && rng.bernoulli(mu)) q -= 1;
      if (rng.bernoulli(p_.lambda)) q += 1;
      next[i] = q;
      rewards[i] = reward(s, a);
    }
  }

 private:
  SpeedQueueParams p_;
};

// The one registration call: name, description, typed parameters (defaults and ranges in one
// place) and a factory.
void register_speed_queue() {
  const SpeedQueueParams d;
  stablerl::model_registry().add(
      {"speed_queue", "one queue, a slow and a fast (costly) service speed",
       stablerl::ParamSchema{ParamDef("lambda", ParamType::kDouble)
                                 .def(d.lambda)
                                 .range(0, 1, true, false)
                                 .doc("arrival probability per slot"),
                             ParamDef("mu_slow", ParamType::kDouble)
                                 .def(d.mu_slow)
                                 .range(0, 1, true, false)
                                 .doc("completion probability at the slow speed"),
                             ParamDef("mu_fast", ParamType::kDouble)
                                 .def(d.mu_fast)
                                 .range(0, 1, true, false)
                                 .doc("completion probability at the fast speed"),
                             ParamDef("speed_cost", ParamType::kDouble)
                                 .def(d.speed_cost)
                                 .at_least(0)
                                 .doc("cost per slot of the fast speed")},
       [](const stablerl::Params& p) -> std::unique_ptr<stablerl::Model> {
         return std::make_unique<SpeedQueue>(SpeedQueueParams{
             p.real("lambda"), p.real("mu_slow"), p.real("mu_fast"), p.real("speed_cost")});
       }});
}

}  // namespace

int main(int argc, char** argv) {
  register_speed_queue();
  const std::uint64_t steps = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 5000;
  try {
    for (const char* policy : {"greedy-grid-sparse-sampling(C=20,H=12,gamma=0.95)", "random"}) {
      stablerl::RunSpec spec;
      spec.model = "speed_queue";
      spec.policy = policy;
      spec.simulation.steps = steps;
      spec.simulation.reps = 4;
      const stablerl::RunResult r = stablerl::run(spec);
      std::cout << policy << ": average cost " << -r.aggregate.mean_reward.mean << " +- "
                << r.aggregate.mean_reward.se << ", time-average queue "
                << r.aggregate.time_avg_l1.mean << ", verdict " << r.stability->verdict << "\n";
    }
  } catch (const stablerl::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
