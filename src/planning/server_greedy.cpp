#include "server_greedy.hpp"

#include <algorithm>

#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/quadratic_policy.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {

std::optional<ServerGreedy> ServerGreedy::make(const Model& model) {
  const QueueingModel* q = model.queueing();
  if (!q || !q->one_event_per_step() || !q->independent_servers()) return std::nullopt;
  const std::size_t d = q->num_classes(), servers = q->num_servers();
  if (d != model.dim() || d == 0) return std::nullopt;
  ServerGreedy g;
  g.q_ = q;
  g.d_ = d;
  g.servable_.resize(servers);
  g.rate_.resize(servers);
  std::vector<int> owners(d, 0);
  for (std::size_t m = 0; m < servers; ++m) {
    for (std::size_t k = 0; k < d; ++k) {
      const double mu = q->service_rate(m, k);
      if (mu > 0) {
        g.servable_[m].push_back(static_cast<int>(k));
        g.rate_[m].push_back(mu);
        ++owners[k];
      }
    }
  }
  // Two servers on one class move its jobs only while it holds more jobs than the servers
  // before them: their choices interact, and the per-server argmin is no longer exact.
  if (std::any_of(owners.begin(), owners.end(), [](int n) { return n > 1; })) return std::nullopt;
  g.routes_.resize(d);
  g.exit_.resize(d);
  g.diag_.resize(d);
  for (std::size_t k = 0; k < d; ++k) {
    double stay = 0;
    for (std::size_t j = 0; j < d; ++j) {
      const double p = q->routing(k, j);
      stay += p;
      if (p > 0 && j != k) g.routes_[k].emplace_back(j, p);  // k -> k leaves s as it is
    }
    g.exit_[k] = std::max(0.0, 1.0 - stay);
    g.diag_[k] = k * d - k * (k - 1) / 2;
  }
  g.g_.resize(d);
  g.choice_.resize(servers);
  return g;
}

double ServerGreedy::service_change(const QuadraticValue& h, std::size_t k) const {
  const std::vector<double>& u = h.quadratic;
  const double gk = g_[k], ukk = u[diag_[k]];
  double v = exit_[k] * (ukk - gk);  // D = -e_k: -g_k + U_kk
  for (const auto& [j, p] : routes_[k]) {
    // D = e_j - e_k: g_j - g_k + U_kk + U_jj - U_{min(k,j) max(k,j)}.
    const std::size_t lo = std::min(j, k), hi = std::max(j, k);
    v += p * (g_[j] - gk + ukk + u[diag_[j]] - u[diag_[lo] + (hi - lo)]);
  }
  return v;
}

std::size_t ServerGreedy::act(const QuadraticValue& h, State s, const WorkConservingModel* view) {
  const std::size_t d = d_;
  // g = a + (U + U^T) s over the upper triangle, row by row.
  std::copy(h.linear.begin(), h.linear.end(), g_.begin());
  std::size_t at = 0;
  for (std::size_t i = 0; i < d; ++i) {
    double row = 0;
    for (std::size_t j = i; j < d; ++j) {
      const double u = h.quadratic[at++];
      row += u * s[j];
      g_[j] += u * s[i];
    }
    g_[i] += row;
  }
  std::size_t preferred = 0;  // the view's choices, read off its mapping of all-idle
  if (view) {
    std::fill(choice_.begin(), choice_.end(), -1);
    preferred = view->effective(s, q_->action_for(choice_));
  }
  for (std::size_t m = 0; m < servable_.size(); ++m) {
    const auto& classes = servable_[m];
    bool work = false;
    for (int k : classes) work |= s[static_cast<std::size_t>(k)] > 0;
    int best = -1;
    double best_value = 0;  // idling (or serving an empty class) changes nothing
    if (view && work) {
      // The view carries idling out as its own choice, which then comes first among ties.
      best = q_->served_class(preferred, m);
      const auto at_best = std::find(classes.begin(), classes.end(), best) - classes.begin();
      best_value = rate_[m][static_cast<std::size_t>(at_best)] *
                   service_change(h, static_cast<std::size_t>(best));
    }
    for (std::size_t i = 0; i < classes.size(); ++i) {
      const auto k = static_cast<std::size_t>(classes[i]);
      if (!(s[k] > 0)) continue;
      const double v = rate_[m][i] * service_change(h, k);
      if (v < best_value) {
        best_value = v;
        best = classes[i];
      }
    }
    choice_[m] = best;
  }
  return q_->action_for(choice_);
}

double ServerGreedy::cost_per_decision() const {
  double terms = 0;
  for (const auto& classes : servable_) {
    for (int k : classes)
      terms += 1.0 + static_cast<double>(routes_[static_cast<std::size_t>(k)].size());
  }
  const double coefficients = static_cast<double>(QuadraticValue::num_coefficients(d_));
  return 1.0 + terms / coefficients;
}

}  // namespace stablerl
