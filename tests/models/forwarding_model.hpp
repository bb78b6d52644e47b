#pragma once
// A model that hands what every model must say to another, for tests that change one thing a
// model says (its step bounds, which of Model's defaults it takes) and keep the rest.

#include <cstddef>
#include <span>
#include <string>

#include "stablerl/core/model.hpp"

namespace stablerl::test_support {

/// Forwards the name, parameters, shape, samples and deterministic reward to `inner`; every
/// other virtual is Model's default unless a subclass forwards or overrides it.
class ForwardingModel : public Model {
 public:
  explicit ForwardingModel(const Model& inner) : inner_(inner) {}
  std::string name() const override { return inner_.name(); }
  ParamMap params() const override { return inner_.params(); }
  std::size_t dim() const override { return inner_.dim(); }
  std::size_t num_actions() const override { return inner_.num_actions(); }
  std::string action_name(std::size_t a) const override { return inner_.action_name(a); }
  RewardBounds reward_bounds() const override { return inner_.reward_bounds(); }
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override {
    inner_.sample(s, a, n, rng, next, rewards);
  }
  bool deterministic_reward() const override { return inner_.deterministic_reward(); }
  double reward(State s, std::size_t a) const override { return inner_.reward(s, a); }

 protected:
  const Model& inner() const { return inner_; }

 private:
  const Model& inner_;
};

/// A ForwardingModel that also forwards the explicit transitions.
class ExplicitForwardingModel : public ForwardingModel {
 public:
  using ForwardingModel::ForwardingModel;
  bool transitions(State s, std::size_t a, Transitions& out) const override {
    return inner().transitions(s, a, out);
  }
  bool has_transitions() const override { return inner().has_transitions(); }
};

}  // namespace stablerl::test_support
