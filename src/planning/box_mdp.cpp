// Building the box MDP: transition templates per boundary pattern, or per state.

#include "box_mdp.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl::detail {
namespace {

// Above this many stored entries the tables would not fit comfortably in the 24 GiB this tool
// is sized for (16 bytes each, plus the row starts).
constexpr double kMaxEntries = 4e8;
// States per slab at least, so that a parallel sweep's tasks are not dominated by scheduling.
constexpr std::size_t kMinSlabStates = 4096;

using Moves = std::vector<std::pair<std::int64_t, double>>;

class Builder {
 public:
  Builder(const Model& model, std::int64_t cap, BoxMdp& box)
      : model_(model), cap_(cap), box_(box) {}

  // The moves of (x, a) as sorted, merged (offset, probability) pairs; the largest change of the
  // first coordinate goes to max_dx0_.
  Moves moves(const std::vector<double>& x, std::size_t a) {
    model_.transitions(x, a, tr_);
    last_reward_ = tr_.reward;
    last_penalty_ = lost_job_penalty(tr_, charges_);
    Moves out;
    out.reserve(tr_.size());
    const std::size_t d = box_.dim;
    for (std::size_t j = 0; j < tr_.size(); ++j) {
      if (tr_.prob[j] == 0) continue;
      const State next(tr_.states.data() + j * d, d);
      const std::size_t target = box_.index(next);  // throws outside the box
      std::int64_t off = 0;
      for (std::size_t k = 0; k < d; ++k) {
        off += (static_cast<std::int64_t>(next[k]) - static_cast<std::int64_t>(x[k])) *
               static_cast<std::int64_t>(box_.stride[k]);
      }
      (void)target;
      max_dx0_ =
          std::max(max_dx0_,
                   static_cast<std::size_t>(std::llabs(static_cast<std::int64_t>(next[0] - x[0]))));
      out.emplace_back(off, tr_.prob[j]);
    }
    std::sort(out.begin(), out.end());
    Moves merged;
    for (const auto& [off, p] : out) {
      if (!merged.empty() && merged.back().first == off) {
        merged.back().second += p;
      } else {
        merged.emplace_back(off, p);
      }
    }
    return merged;
  }

  // Appends one pattern: the entries all actions share (at the smallest probability any action
  // gives the offset), then each action's remainder.
  void add_pattern(const std::vector<Moves>& per_action) {
    Moves common = per_action[0];
    for (std::size_t a = 1; a < per_action.size(); ++a) {
      Moves kept;
      std::size_t j = 0;
      for (const auto& [off, p] : common) {
        while (j < per_action[a].size() && per_action[a][j].first < off) ++j;
        if (j < per_action[a].size() && per_action[a][j].first == off) {
          kept.emplace_back(off, std::min(p, per_action[a][j].second));
        }
      }
      common.swap(kept);
    }
    auto push = [&](std::int64_t off, double p) {
      box_.offset.push_back(off);
      box_.prob.push_back(p);
    };
    box_.start.push_back(box_.offset.size());
    for (const auto& [off, p] : common) push(off, p);
    for (const Moves& m : per_action) {
      box_.start.push_back(box_.offset.size());
      std::size_t j = 0;
      for (const auto& [off, p] : m) {
        while (j < common.size() && common[j].first < off) ++j;
        const double shared = j < common.size() && common[j].first == off ? common[j].second : 0;
        if (p - shared > 0) push(off, p - shared);
      }
    }
    if (static_cast<double>(box_.offset.size()) > kMaxEntries) {
      throw Error("cap", std::to_string(cap_),
                  fmt::format("a box whose transition table has at most {:.3g} entries "
                              "(this model's transitions are stored per state)",
                              kMaxEntries));
    }
  }

  double last_reward() const { return last_reward_; }
  /// The lost-job charge of the last moves() call.
  double last_penalty() const { return last_penalty_; }
  void set_charges(std::vector<double> c) { charges_ = std::move(c); }
  std::size_t max_dx0() const { return max_dx0_; }

 private:
  const Model& model_;
  std::int64_t cap_;
  BoxMdp& box_;
  Transitions tr_;
  double last_reward_ = 0, last_penalty_ = 0;
  std::vector<double> charges_;
  std::size_t max_dx0_ = 0;
};

// The model's boundary width where it claims one and the box is wide enough for the patterns
// (M >= 2w), else 0: one pattern per state.
int pattern_width(const Model& model, std::int64_t cap) {
  const int w = model.integer_states() ? model.boundary_width() : 0;
  if (w < 1 || w > 64 || cap < 2 * static_cast<std::int64_t>(w)) return 0;
  return w;
}

bool same_moves(const Moves& a, const Moves& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].first != b[i].first || std::fabs(a[i].second - b[i].second) > 1e-12) return false;
  }
  return true;
}

void build_patterns(const Model& model, std::int64_t cap, BoxMdp& box, Builder& b,
                    bool charged_box) {
  const std::size_t d = box.dim, w = static_cast<std::size_t>(box.width), m = box.side - 1;
  const std::size_t classes = 2 * w + 1;
  box.patterns = 1;
  for (std::size_t k = 0; k < d; ++k) box.patterns *= classes;
  if (charged_box) box.penalty.assign(box.patterns * box.actions, 0.0);
  std::vector<std::size_t> digit(d);
  std::vector<double> rep(d), other(d);
  std::vector<Moves> per_action(box.actions);
  for (std::size_t p = 0; p < box.patterns; ++p) {
    std::size_t rest = p;
    for (std::size_t k = d; k-- > 0;) {
      digit[k] = rest % classes;
      rest /= classes;
    }
    // The representative; interior coordinates are checked again at two other values, since
    // the templates are only right if the model's claim of translation invariance is.
    bool interior = false;
    for (std::size_t k = 0; k < d; ++k) {
      const std::size_t c = digit[k];
      rep[k] = static_cast<double>(c < w ? c : (c == w ? w : m - (2 * w - c)));
      interior |= c == w;
    }
    const bool charged = !box.penalty.empty();
    for (std::size_t a = 0; a < box.actions; ++a) {
      per_action[a] = b.moves(rep, a);
      if (charged) box.penalty[p * box.actions + a] = b.last_penalty();
    }
    if (interior) {
      for (std::size_t alt : {m - w, (m / 2 < w ? w : std::min(m / 2, m - w))}) {
        for (std::size_t k = 0; k < d; ++k) {
          other[k] = digit[k] == w ? static_cast<double>(alt) : rep[k];
        }
        for (std::size_t a = 0; a < box.actions; ++a) {
          const bool same = same_moves(per_action[a], b.moves(other, a));
          if (!same ||
              (charged && std::fabs(b.last_penalty() - box.penalty[p * box.actions + a]) > 1e-9)) {
            throw Error(fmt::format(
                "model {} declares translation-invariant transitions, but action {} moves "
                "differently at ({}) than at ({})",
                model.name(), model.action_name(a), format_double_list(other),
                format_double_list(rep)));
          }
        }
      }
    }
    b.add_pattern(per_action);
  }
  box.start.push_back(box.offset.size());
  (void)cap;
}

void build_per_state(BoxMdp& box, Builder& b) {
  box.patterns = box.states;
  box.reward.resize(box.states * box.actions);
  box.reward_per_action = true;
  std::vector<double> x(box.dim);
  std::vector<Moves> per_action(box.actions);
  for (std::size_t i = 0; i < box.states; ++i) {
    box.decode(i, x);
    for (std::size_t a = 0; a < box.actions; ++a) {
      per_action[a] = b.moves(x, a);
      box.reward[i * box.actions + a] = b.last_reward() - b.last_penalty();
    }
    b.add_pattern(per_action);
  }
  box.start.push_back(box.offset.size());
}

// R(x, a) at every state; one value per state when the actions agree everywhere.
void fill_rewards(const Model& model, BoxMdp& box) {
  const std::size_t n = box.states, actions = box.actions;
  std::vector<double> all(n * actions);
  std::vector<double> x(box.dim, 0.0);
  bool per_action = false;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t a = 0; a < actions; ++a) {
      all[i * actions + a] = model.reward(x, a);
      per_action |= all[i * actions + a] != all[i * actions];
    }
    // Odometer over the coordinates, the last fastest.
    for (std::size_t k = box.dim; k-- > 0;) {
      if (++x[k] < static_cast<double>(box.side)) break;
      x[k] = 0;
    }
  }
  box.reward_per_action = per_action;
  if (per_action) {
    box.reward = std::move(all);
    return;
  }
  box.reward.resize(n);
  for (std::size_t i = 0; i < n; ++i) box.reward[i] = all[i * actions];
}

}  // namespace

double lost_job_penalty(const Transitions& tr, const std::vector<double>& charges) {
  double penalty = 0;
  for (std::size_t k = 0; k < tr.lost.size() && k < charges.size(); ++k) {
    if (tr.lost[k] > 0) penalty += tr.lost[k] * charges[k];
  }
  return penalty;
}

BoxMdp build_box(const Model& model, std::int64_t cap, LostJobs lost_jobs) {
  if (cap < 1) throw Error("cap", std::to_string(cap), "an integer >= 1");
  if (!model.has_transitions()) {
    throw Error("value-iteration needs explicit transitions, which model " + model.name() +
                " does not offer with these parameters");
  }
  BoxMdp box;
  box.dim = model.dim();
  box.actions = model.num_actions();
  box.side = static_cast<std::size_t>(cap) + 1;
  const double states_d = std::pow(static_cast<double>(box.side), static_cast<double>(box.dim));
  const int width = pattern_width(model, cap);
  const bool patterns = width > 0;
  // Templates need a value, a reward and a policy entry per state; stored tables also their
  // rows. 2^32 states is far past what a sweep can visit in minutes.
  const double limit = patterns ? 4e9 : kMaxEntries / 4 / static_cast<double>(box.actions);
  if (!(states_d <= limit)) {
    throw Error("cap", std::to_string(cap),
                fmt::format("a box of at most {:.3g} states for this model; (M+1)^d = {:.3g}",
                            limit, states_d));
  }
  box.states = static_cast<std::size_t>(states_d);
  box.stride.assign(box.dim, 1);
  for (std::size_t k = box.dim; k-- > 1;) box.stride[k - 1] = box.stride[k] * box.side;
  Builder b(model, cap, box);
  const bool charged = lost_jobs == LostJobs::kCharge;
  if (charged) {
    box.charges = lost_job_charges(model, cap);
    b.set_charges(box.charges);
  }
  if (patterns) {
    box.width = width;
    build_patterns(model, cap, box, b, charged);
    fill_rewards(model, box);
  } else {
    build_per_state(box, b);
  }
  const std::size_t plane = box.stride[0];
  box.slab_planes = std::max<std::size_t>({b.max_dx0(), 1, (kMinSlabStates + plane - 1) / plane});
  box.slab_planes = std::min(box.slab_planes, box.side);
  return box;
}

double box_bytes(const Model& model, std::int64_t cap, bool with_q) {
  const double d = static_cast<double>(model.dim()), a = static_cast<double>(model.num_actions());
  const double states = std::pow(static_cast<double>(cap) + 1, d);
  // Two value arrays (a finite horizon needs both), the policy, the rewards.
  double bytes = states * (16 + 4 + 8 * a);
  if (with_q) bytes += states * a * 8;
  if (const int w = pattern_width(model, cap); w > 0) {
    const double patterns = std::pow(2.0 * w + 1, d);
    return bytes + patterns * a * 64 * 16;
  }
  double outcomes = 1;
  if (model.has_transitions()) {
    // Interior states have every outcome that a boundary state has, and more.
    const std::vector<double> middle(model.dim(), static_cast<double>(cap / 2));
    Transitions tr;
    for (std::size_t act = 0; act < model.num_actions(); ++act) {
      if (model.transitions(middle, act, tr))
        outcomes = std::max(outcomes, static_cast<double>(tr.size()));
    }
  }
  return bytes + states * (a + 1) * 8 + states * a * outcomes * 16;
}

}  // namespace stablerl::detail

namespace stablerl {

std::vector<double> lost_job_charges(const Model& model, std::int64_t cap) {
  const QueueingModel& q = require_queueing(model, "lost_jobs");
  if (model.reward_bounds().bounded()) {
    throw Error("lost_jobs", "charge",
                "block for a bounded reward (the charge is a holding cost, for linear rewards)");
  }
  const std::size_t k = q.num_classes();
  // Per-step completion probability of each class with every able server on it.
  std::vector<double> p(k, 0.0);
  for (std::size_t c = 0; c < k; ++c) {
    for (std::size_t s = 0; s < q.num_servers(); ++s) p[c] += q.service_rate(s, c);
    p[c] = std::min(1.0, p[c] / q.time_scale());
  }
  // Expected later visits V = R + R V, iterated from 0: exact after k rounds for acyclic
  // routes, geometric for feedback (an open network's routing matrix has spectral radius < 1).
  std::vector<double> visits(k * k, 0.0);
  for (std::size_t round = 0; round < 100000; ++round) {
    double moved = 0;
    std::vector<double> next(k * k, 0.0);
    for (std::size_t i = 0; i < k; ++i) {
      for (std::size_t j = 0; j < k; ++j) {
        double v = q.routing(i, j);
        for (std::size_t l = 0; l < k; ++l) v += q.routing(i, l) * visits[l * k + j];
        moved = std::max(moved, std::fabs(v - visits[i * k + j]));
        next[i * k + j] = v;
      }
    }
    visits.swap(next);
    if (moved < 1e-13) break;
  }
  std::vector<double> charge(k, 0.0);
  for (std::size_t c = 0; c < k; ++c) {
    // A class nobody serves never completes: its lost job would stay forever.
    if (p[c] <= 0) {
      charge[c] = INFINITY;
      continue;
    }
    charge[c] = q.holding_cost(c) * static_cast<double>(cap + 1) / p[c];
    for (std::size_t j = 0; j < k; ++j) {
      if (visits[c * k + j] > 0) charge[c] += visits[c * k + j] * q.holding_cost(j) / p[j];
    }
  }
  return charge;
}

}  // namespace stablerl
