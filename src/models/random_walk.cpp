#include "stablerl/models/random_walk.hpp"

#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

ParamSchema RandomWalk::schema() {
  const RandomWalkParams d;
  return {ParamDef("p", ParamType::kDouble)
              .def(d.p)
              .range(0.5, 1.0)
              .doc("probability of moving in the chosen direction, in [0.5, 1]"),
          ParamDef("noise", ParamType::kDouble)
              .def(d.noise)
              .range(0.0, 1.0, false, true)
              .doc("width of the uniform reward noise, in [0, 1)"),
          ParamDef("init", ParamType::kDouble)
              .def(d.init)
              .range(0, 1e15)
              .integral()
              .doc("starting position, a nonnegative integer")};
}

RandomWalk::RandomWalk(RandomWalkParams p) : p_(p) {
  static const ParamSchema ranges = schema();
  ranges["p"].check(p_.p);
  ranges["noise"].check(p_.noise);
  ranges["init"].check(p_.init);
}

ParamMap RandomWalk::params() const {
  return {{"p", format_double(p_.p)},
          {"noise", format_double(p_.noise)},
          {"init", format_double(p_.init)}};
}

RewardBounds RandomWalk::reward_bounds() const {
  return {-p_.noise / 2, 1.0 + p_.noise / 2};
}

double RandomWalk::reward(State s, std::size_t) const {
  if (p_.noise != 0.0) return Model::reward(s, 0);
  return 1.0 / (1.0 + s[0]);
}

void RandomWalk::sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                        std::span<double> rewards) const {
  const double base = 1.0 / (1.0 + s[0]);
  const double down_prob = a == 0 ? p_.p : 1.0 - p_.p;
  for (std::size_t i = 0; i < n; ++i) {
    const bool down = rng.uniform() < down_prob;
    next[i] = down ? std::max(s[0] - 1.0, 0.0) : s[0] + 1.0;
    rewards[i] = p_.noise == 0.0 ? base : base + p_.noise * (rng.uniform() - 0.5);
  }
}

bool RandomWalk::transitions(State s, std::size_t a, Transitions& out) const {
  if (!has_transitions()) return false;
  out.clear();
  out.reward = reward(s, a);
  const double down_prob = a == 0 ? p_.p : 1.0 - p_.p;
  if (down_prob > 0) {
    out.prob.push_back(down_prob);
    out.states.push_back(std::max(s[0] - 1.0, 0.0));
  }
  if (down_prob < 1) {
    out.prob.push_back(1.0 - down_prob);
    out.states.push_back(s[0] + 1.0);
  }
  return true;
}

bool RandomWalk::valid_state(State s) const {
  return s.size() == 1 && std::isfinite(s[0]) && s[0] >= 0 && s[0] == std::floor(s[0]);
}

}  // namespace stablerl
