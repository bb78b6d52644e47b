#include "stablerl/core/shadow_average.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/cholesky.hpp"

namespace stablerl {
namespace {

std::size_t degree_for(std::size_t d) {
  return d <= 6 ? 3 : d <= 12 ? 2 : 1;
}

std::size_t count_features(std::size_t d, std::size_t degree) {
  if (degree == 1) return 2 * d;  // s_i and s_i^2
  std::size_t m = d + d * (d + 1) / 2;
  if (degree == 3) m += d * (d + 1) * (d + 2) / 6;
  return m;
}

}  // namespace

void ShadowAverage::Segment::init(std::uint64_t steps, std::size_t m) {
  len = std::max<std::uint64_t>(1, steps / kSegmentBatches);
  r.assign(kSegmentBatches, 0.0);
  if (m == 0) {
    c.assign(kSegmentBatches, 0.0);
  } else {
    z.assign(kSegmentBatches * m, 0.0);
  }
}

std::size_t ShadowAverage::Segment::batch() const {
  return static_cast<std::size_t>(std::min<std::uint64_t>(n / len, kSegmentBatches - 1));
}

void ShadowAverage::Sums::init(std::size_t m) {
  fit_z.assign(m, 0.0);
  fit_zr.assign(m, 0.0);
  fit_zz.assign(m * (m + 1) / 2, 0.0);
}

void ShadowAverage::Sums::add(double reward, const std::vector<double>& z) {
  ++n_fit;
  fit_r += reward;
  const std::size_t m = z.size();
  for (std::size_t k = 0, t = 0; k < m; ++k) {
    const double zk = z[k];
    fit_z[k] += zk;
    fit_zr[k] += zk * reward;
    for (std::size_t j = 0; j <= k; ++j) fit_zz[t + j] += zk * z[j];
    t += k + 1;
  }
}

ShadowAverage::ShadowAverage(std::size_t d, std::uint64_t steps, bool clip, RewardBounds bounds)
    : bounds_(bounds),
      d_(d),
      degree_(degree_for(d)),
      m_(count_features(d, degree_)),
      clip_(clip),
      half_steps_(steps / 2),
      first_block_(std::max<std::uint64_t>(
          kFitStride * std::max<std::uint64_t>(kFitPerFeature * m_, kMinFit), steps / 8)),
      next_block_(first_block_) {
  // Only the state of the estimator in use: the fit's sums cost m^2 / 2 each.
  if (clip_) {
    all_.init(m_);
    sum_z0_.assign(m_, 0.0);
    first_.init(first_block_, m_);
    seen_.assign(d_, 0.0);
    x_.resize(d_);
    z_clipped_.resize(m_);
  } else {
    for (Half& h : half_) {
      h.sum_z.assign(m_, 0.0);
      h.fit.init(m_);
    }
  }
  phi_s_.resize(m_);
  phi_next_.resize(m_);
  z_.resize(m_);
}

void ShadowAverage::features(const double* s, double* out) const {
  std::copy(s, s + d_, out);
  double* k = out + d_;
  if (degree_ == 1) {
    for (std::size_t i = 0; i < d_; ++i) k[i] = s[i] * s[i];
    return;
  }
  // Degree 2, the upper triangle row by row: row i is s_i x s[i..d).
  double* p2 = k;
  for (std::size_t i = 0; i < d_; ++i) {
    for (std::size_t j = i; j < d_; ++j) *k++ = s[i] * s[j];
  }
  if (degree_ < 3) return;
  // Degree 3, (i, j, l) with i <= j <= l: s_i x the degree-2 products from row i on, which
  // are contiguous in that layout.
  const double* end2 = k;
  const double* row = p2;
  for (std::size_t i = 0; i < d_; ++i) {
    for (const double* q = row; q != end2; ++q) *k++ = s[i] * *q;
    row += d_ - i;
  }
}

void ShadowAverage::step_z(State s, const Transitions& next, const double* cap, double* z) {
  // Z = sum_o p_o phi(x_o) - (sum_o p_o) phi(s) over the entries that move, each state read
  // clipped to [-cap, cap] coordinate by coordinate where cap is given.
  const auto at = [&](const double* x) {
    if (!cap) return x;
    for (std::size_t i = 0; i < d_; ++i) x_[i] = std::clamp(x[i], -cap[i], cap[i]);
    return static_cast<const double*>(x_.data());
  };
  std::fill(z, z + m_, 0.0);
  double moved = 0;
  for (std::size_t o = 0; o < next.size(); ++o) {
    const double* x = next.states.data() + o * d_;
    if (std::equal(x, x + d_, s.begin())) continue;
    features(at(x), phi_next_.data());
    const double p = next.prob[o];
    moved += p;
    for (std::size_t k = 0; k < m_; ++k) z[k] += p * phi_next_[k];
  }
  if (moved > 0) {
    features(at(s.data()), phi_s_.data());
    for (std::size_t k = 0; k < m_; ++k) z[k] -= moved * phi_s_[k];
  }
}

void ShadowAverage::add(State s, double reward, const Transitions& next) {
  if (clip_) {
    add_forward(s, reward, next);
  } else {
    add_halves(s, reward, next);
  }
  ++n_;
}

void ShadowAverage::add_halves(State s, double reward, const Transitions& next) {
  Half& h = half_[n_ < half_steps_ ? 0 : 1];
  step_z(s, next, nullptr, z_.data());
  h.sum_r += reward;
  for (std::size_t k = 0; k < m_; ++k) h.sum_z[k] += z_[k];
  // beta is fitted on every kFitStride-th step: any fixed beta leaves the estimate unbiased, and
  // the fit's error costs variance of second order while the covariance costs m^2 / 2 per step.
  if (h.n++ % kFitStride == 0) h.fit.add(reward, z_);
}

void ShadowAverage::add_forward(State s, double reward, const Transitions& next) {
  if (n_ == next_block_) {
    // A block begins: weighted by the fit on every step before it, read within twice the
    // range that fit saw. Both are fixed before any of its steps is read.
    beta_ = fit(all_);
    cap_ = seen_;
    for (double& c : cap_) c *= kClipMargin;
    blocks_.emplace_back().init(next_block_, 0);  // [t, 2t): t steps
    next_block_ *= 2;
  }
  step_z(s, next, nullptr, z_.data());
  bool beyond = false;
  const auto track = [&](const double* x) {
    for (std::size_t i = 0; i < d_; ++i) {
      const double a = std::fabs(x[i]);
      beyond |= !cap_.empty() && !(a <= cap_[i]);
      seen_[i] = std::max(seen_[i], a);
    }
  };
  track(s.data());
  for (std::size_t o = 0; o < next.size(); ++o) track(next.states.data() + o * d_);
  sum_r_ += reward;
  if (n_ < first_block_) {
    for (std::size_t k = 0; k < m_; ++k) sum_z0_[k] += z_[k];
    const std::size_t b = first_.batch();
    first_.r[b] += reward;
    double* zb = first_.z.data() + b * m_;
    for (std::size_t k = 0; k < m_; ++k) zb[k] += z_[k];
    ++first_.n;
  } else if (!beta_.empty()) {
    const double* z = z_.data();
    if (beyond) {
      step_z(s, next, cap_.data(), z_clipped_.data());
      z = z_clipped_.data();
      ++clipped_;
    }
    double c = 0;
    for (std::size_t k = 0; k < m_; ++k) c += beta_[k] * z[k];
    controlled_ += c;
    Segment& seg = blocks_.back();
    const std::size_t b = seg.batch();
    seg.r[b] += reward;
    seg.c[b] += c;
    ++seg.n;
  }
  if (n_ % kFitStride == 0) all_.add(reward, z_);
}

double ShadowAverage::plain_mean() const {
  if (n_ == 0) return 0.0;
  const double sum = clip_ ? sum_r_ : half_[0].sum_r + half_[1].sum_r;
  return sum / static_cast<double>(n_);
}

std::vector<double> ShadowAverage::fit(const Sums& h) const {
  if (h.n_fit <= 2 * m_) return {};
  const double f = static_cast<double>(h.n_fit);
  // beta = Cov(Z)^-1 Cov(Z, r) from the centred sums.
  std::vector<double> a(m_ * m_, 0.0), b(m_);
  for (std::size_t k = 0, t = 0; k < m_; ++k) {
    b[k] = h.fit_zr[k] / f - (h.fit_z[k] / f) * (h.fit_r / f);
    for (std::size_t j = 0; j <= k; ++j, ++t) {
      a[k * m_ + j] = a[j * m_ + k] = h.fit_zz[t] / f - (h.fit_z[k] / f) * (h.fit_z[j] / f);
    }
  }
  // Solved on the correlation scale (the cubic features are 10^4 times the linear ones) with a
  // ridge of 1e-10 that damps near-collinear directions, by Cholesky. A Z_k whose centred
  // variance is at round-off level against its second moment did not vary (a class no job
  // reaches, or one that never empties: its drift is constant) and gets weight 0; scaled up,
  // its rounding noise would weigh it arbitrarily.
  std::vector<double> scale(m_);
  for (std::size_t k = 0; k < m_; ++k) {
    const double v = a[k * m_ + k];
    const double second = h.fit_zz[k * (k + 1) / 2 + k] / f;
    scale[k] = v > 1e-9 * second && std::isfinite(v) ? 1 / std::sqrt(v) : 0.0;
  }
  for (std::size_t k = 0; k < m_; ++k) {
    b[k] *= scale[k];
    for (std::size_t j = 0; j < m_; ++j) a[k * m_ + j] *= scale[k] * scale[j];
    a[k * m_ + k] += 1e-10;
  }
  std::vector<double> l;
  cholesky_lower(a, m_, l);
  std::vector<double> y(m_, 0.0), beta(m_, 0.0);
  for (std::size_t k = 0; k < m_; ++k) {
    double v = b[k];
    for (std::size_t j = 0; j < k; ++j) v -= l[k * m_ + j] * y[j];
    y[k] = l[k * m_ + k] > 0 ? v / l[k * m_ + k] : 0.0;
  }
  for (std::size_t k = m_; k-- > 0;) {
    double v = y[k];
    for (std::size_t j = k + 1; j < m_; ++j) v -= l[j * m_ + k] * beta[j];
    beta[k] = l[k * m_ + k] > 0 ? v / l[k * m_ + k] : 0.0;
  }
  for (std::size_t k = 0; k < m_; ++k) beta[k] *= scale[k];
  return beta;
}

ShadowAverage::Reading ShadowAverage::reading() const {
  if (!clip_) {
    const std::vector<double> beta[2] = {fit(half_[1].fit), fit(half_[0].fit)};
    if (beta[0].empty() || beta[1].empty()) return {plain_mean(), false};
    double controlled = 0;
    for (int i = 0; i < 2; ++i) {
      controlled += half_[i].sum_r;
      for (std::size_t k = 0; k < m_; ++k) controlled -= beta[i][k] * half_[i].sum_z[k];
    }
    return checked(controlled / static_cast<double>(n_));
  }
  const Forward f = forward();
  if (!f.ok) return {plain_mean(), false};
  Reading r = checked(f.value / static_cast<double>(n_));
  r.plain_steps = f.plain;
  return r;
}

ShadowAverage::Forward ShadowAverage::forward() const {
  // Until a block past t_1 has begun, only fits that include the steps they weigh exist.
  if (n_ <= first_block_) return {};
  const std::vector<double> beta = fit(all_);
  if (beta.empty()) return {};
  Forward f{sum_r_ - controlled_, 0, true};
  if (noisier_than_plain(first_, &beta)) {
    f.plain += first_.n;
  } else {
    for (std::size_t k = 0; k < m_; ++k) f.value -= beta[k] * sum_z0_[k];
  }
  for (const Segment& block : blocks_) {
    if (!noisier_than_plain(block, nullptr)) continue;
    // (Added back batch by batch: the block's share of controlled_.)
    for (double c : block.c) f.value += c;
    f.plain += block.n;
  }
  return f;
}

bool ShadowAverage::noisier_than_plain(const Segment& seg, const std::vector<double>* beta) const {
  const std::size_t full =
      static_cast<std::size_t>(std::min<std::uint64_t>(seg.n / seg.len, kSegmentBatches));
  if (full < kMinBatches) return false;
  // Batch means of the rewards, of the control and of their difference over the full batches
  // (the last of kSegmentBatches holds any steps past the others). The fit adds noise where
  // the controlled means vary more than the plain ones and the control more than the rewards:
  // the second keeps an excursion that dominates both, whose controlled and plain means then
  // differ by little and either way, from reading a sound block plain (the excursion test).
  double sp = 0, sp2 = 0, sc = 0, sc2 = 0, sq = 0, sq2 = 0;
  for (std::size_t b = 0; b < full; ++b) {
    const double count = static_cast<double>(
        b + 1 == kSegmentBatches ? seg.n - seg.len * (kSegmentBatches - 1) : seg.len);
    double c = 0;
    if (beta) {
      const double* zb = seg.z.data() + b * m_;
      for (std::size_t k = 0; k < m_; ++k) c += (*beta)[k] * zb[k];
    } else {
      c = seg.c[b];
    }
    const double p = seg.r[b] / count, q = c / count;
    sp += p;
    sp2 += p * p;
    sc += q;
    sc2 += q * q;
    sq += p - q;
    sq2 += (p - q) * (p - q);
  }
  const double nb = static_cast<double>(full);
  const double var_rewards = sp2 - sp * sp / nb, var_control = sc2 - sc * sc / nb,
               var_controlled = sq2 - sq * sq / nb;
  return var_controlled > var_rewards && var_control > var_rewards;
}

ShadowAverage::Reading ShadowAverage::checked(double controlled) const {
  if (controlled >= bounds_.lo && controlled <= bounds_.hi) return {controlled, false};
  return {plain_mean(), true};
}

}  // namespace stablerl
