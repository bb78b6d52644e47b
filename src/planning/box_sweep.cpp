// Bellman sweeps over a box MDP's templates.

#include "box_sweep.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace stablerl::detail {
namespace {

// Walks the states of one slab in index order, keeping each state's pattern up to date.
class PatternCursor {
 public:
  PatternCursor(const BoxMdp& box, std::size_t begin) : box_(box) {
    if (box.width == 0) return;
    const std::size_t d = box.dim, classes = 2 * static_cast<std::size_t>(box.width) + 1;
    x_.resize(d);
    weight_.assign(d, 1);
    for (std::size_t k = d; k-- > 1;) weight_[k - 1] = weight_[k] * classes;
    std::size_t rest = begin;
    for (std::size_t k = d; k-- > 0;) {
      x_[k] = rest % box.side;
      rest /= box.side;
    }
    recompute_prefix();
  }

  std::size_t pattern(std::size_t i) const {
    if (box_.width == 0) return i;
    return prefix_ + box_.coordinate_class(x_.back()) * weight_.back();
  }

  void advance() {
    if (box_.width == 0) return;
    if (++x_.back() < box_.side) return;
    std::size_t k = x_.size() - 1;
    x_[k] = 0;
    while (k-- > 0) {
      if (++x_[k] < box_.side) break;
      x_[k] = 0;
    }
    recompute_prefix();
  }

 private:
  void recompute_prefix() {
    prefix_ = 0;
    for (std::size_t k = 0; k + 1 < x_.size(); ++k) {
      prefix_ += box_.coordinate_class(x_[k]) * weight_[k];
    }
  }

  const BoxMdp& box_;
  std::vector<std::size_t> x_, weight_;
  std::size_t prefix_ = 0;
};

// (T h)(i) for the state at `at` = read + i with pattern entries s: the best action's backup
// (and the action), or the policy's.
template <Choice kChoice>
double backup_at(const BoxMdp& box, double gamma, std::size_t i, std::size_t pattern,
                 const double* at, std::uint32_t fixed, std::uint32_t& arg) {
  const std::size_t* s = box.start.data() + pattern * (box.actions + 1);
  const std::int64_t* off = box.offset.data();
  const double* prob = box.prob.data();
  double shared = 0;
  for (std::size_t e = s[0]; e < s[1]; ++e) shared += prob[e] * at[off[e]];
  if constexpr (kChoice == Choice::kFixed) {
    double v = shared;
    for (std::size_t e = s[1 + fixed]; e < s[2 + fixed]; ++e) v += prob[e] * at[off[e]];
    arg = fixed;
    return box.reward_of(i, pattern, fixed) + gamma * v;
  } else {
    // The value is the exact max; only the recorded action treats a relative 1e-12 as a tie
    // (the lowest action wins), so that floating-point noise cannot pick a side. Taking the
    // tie-broken action's Q as the value instead would make the backup a contraction only up
    // to 1e-12 |V|, and the sweeps would stall above an absolute tolerance.
    double top = -INFINITY, leader = -INFINITY;
    for (std::size_t a = 0; a < box.actions; ++a) {
      double v = shared;
      for (std::size_t e = s[1 + a]; e < s[2 + a]; ++e) v += prob[e] * at[off[e]];
      const double q = box.reward_of(i, pattern, a) + gamma * v;
      top = std::max(top, q);
      if (a == 0 || q > leader + 1e-12 * std::max(1.0, std::fabs(leader))) {
        leader = q;
        arg = static_cast<std::uint32_t>(a);
      }
    }
    return top;
  }
}

template <Choice kChoice>
SweepStats sweep_slab(const BoxMdp& box, Backup bk, std::size_t slab, const double* read,
                      double* write, std::uint32_t* policy, bool record) {
  SweepStats st;
  const std::size_t plane = box.stride[0];
  const std::size_t begin = slab * box.slab_planes * plane;
  const std::size_t end = std::min(box.side, (slab + 1) * box.slab_planes) * plane;
  PatternCursor cursor(box, begin);
  for (std::size_t i = begin; i < end; ++i, cursor.advance()) {
    std::uint32_t arg = 0;
    const double best =
        backup_at<kChoice>(box, bk.gamma, i, cursor.pattern(i), read + i, policy[i], arg);
    if (kChoice == Choice::kBest && record) policy[i] = arg;
    const double old = read[i];
    st.lo = std::min(st.lo, best - old);
    st.hi = std::max(st.hi, best - old);
    if (write) {
      const double next = bk.relax * (best - bk.shift) + (1 - bk.relax) * old;
      st.change = std::max(st.change, std::fabs(next - old));
      st.size = std::max(st.size, std::fabs(next));
      write[i] = next;
    }
  }
  return st;
}

SweepStats reduce(const std::vector<SweepStats>& per) {
  SweepStats out;
  for (const SweepStats& s : per) {
    out.lo = std::min(out.lo, s.lo);
    out.hi = std::max(out.hi, s.hi);
    out.change = std::max(out.change, s.change);
    out.size = std::max(out.size, s.size);
  }
  return out;
}

// Runs fn(slab) over the slabs of parity 0, then parity 1 (or all at once when `phased` is
// false), in parallel within a phase.
template <class Fn>
void for_slabs(const BoxMdp& box, bool phased, Fn&& fn) {
  const std::size_t n = box.num_slabs();
  if (!phased) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const auto& r) {
      for (std::size_t s = r.begin(); s != r.end(); ++s) fn(s);
    });
    return;
  }
  for (std::size_t parity = 0; parity < 2; ++parity) {
    const std::size_t count = (n + 1 - parity) / 2;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 1), [&](const auto& r) {
      for (std::size_t j = r.begin(); j != r.end(); ++j) fn(2 * j + parity);
    });
  }
}

}  // namespace

SweepStats sweep_in_place(const BoxMdp& box, Backup backup, Choice choice, std::vector<double>& h,
                          std::vector<std::uint32_t>& policy) {
  std::vector<SweepStats> per(box.num_slabs());
  for_slabs(box, true, [&](std::size_t s) {
    per[s] =
        choice == Choice::kBest
            ? sweep_slab<Choice::kBest>(box, backup, s, h.data(), h.data(), policy.data(), true)
            : sweep_slab<Choice::kFixed>(box, backup, s, h.data(), h.data(), policy.data(), false);
  });
  return reduce(per);
}

SweepStats sweep_jacobi(const BoxMdp& box, Backup backup, Choice choice,
                        const std::vector<double>& h, std::vector<double>* out,
                        std::vector<std::uint32_t>& policy) {
  std::vector<SweepStats> per(box.num_slabs());
  double* write = out ? out->data() : nullptr;
  for_slabs(box, false, [&](std::size_t s) {
    per[s] = choice == Choice::kBest ? sweep_slab<Choice::kBest>(box, backup, s, h.data(), write,
                                                                 policy.data(), out != nullptr)
                                     : sweep_slab<Choice::kFixed>(box, backup, s, h.data(), write,
                                                                  policy.data(), false);
  });
  return reduce(per);
}

double state_backup(const BoxMdp& box, double gamma, Choice choice, const std::vector<double>& h,
                    const std::vector<std::uint32_t>& policy, std::size_t i) {
  const std::size_t pattern = PatternCursor(box, i).pattern(i);
  std::uint32_t arg = 0;
  return choice == Choice::kBest
             ? backup_at<Choice::kBest>(box, gamma, i, pattern, h.data() + i, policy[i], arg)
             : backup_at<Choice::kFixed>(box, gamma, i, pattern, h.data() + i, policy[i], arg);
}

void q_values(const BoxMdp& box, double gamma, const std::vector<double>& h,
              std::vector<double>& q) {
  const std::size_t actions = box.actions, row = actions + 1;
  q.resize(box.states * actions);
  for_slabs(box, false, [&](std::size_t slab) {
    const std::size_t plane = box.stride[0];
    const std::size_t begin = slab * box.slab_planes * plane;
    const std::size_t end = std::min(box.side, (slab + 1) * box.slab_planes) * plane;
    PatternCursor cursor(box, begin);
    for (std::size_t i = begin; i < end; ++i, cursor.advance()) {
      const std::size_t pattern = cursor.pattern(i);
      const std::size_t* s = box.start.data() + pattern * row;
      double shared = 0;
      for (std::size_t e = s[0]; e < s[1]; ++e) shared += box.prob[e] * h[i + box.offset[e]];
      for (std::size_t a = 0; a < actions; ++a) {
        double v = shared;
        for (std::size_t e = s[1 + a]; e < s[2 + a]; ++e) v += box.prob[e] * h[i + box.offset[e]];
        q[i * actions + a] = box.reward_of(i, pattern, a) + gamma * v;
      }
    }
  });
}

void normalize(std::vector<double>& h) {
  const double ref = h[0];
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, h.size(), 1 << 16), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) h[i] -= ref;
  });
}

std::uint32_t greedy_action(const double* q, std::size_t actions) {
  std::size_t best = 0;
  for (std::size_t a = 1; a < actions; ++a) {
    if (q[a] > q[best] + 1e-12 * std::max(1.0, std::fabs(q[best]))) best = a;
  }
  return static_cast<std::uint32_t>(best);
}

}  // namespace stablerl::detail
