#pragma once
// The grid oracle's draws for one (grid state, action), apart from its tables: C model samples
// snapped to the grid and folded into distinct keys with counts, or (counts mode) C draws over
// the model's explicit transitions. A draw touches no oracle state, so that the parallel
// oracle can run draws as tasks and link their keys to node ids afterwards, in order.

#include <cstdint>
#include <optional>
#include <vector>

#include "outcome_counts.hpp"

#include "stablerl/core/model.hpp"
#include "stablerl/core/rng.hpp"

namespace stablerl::detail {

/// Whether two grid keys of d coordinates are equal. A plain loop: std::equal on int64 ranges
/// becomes a memcmp call, which dominated the profile for the short keys (d = 2..4) compared.
// A grid key's hash (the oracle's index and the split level's misses off the dense box).
inline std::size_t hash_key(const std::int64_t* key, std::size_t d) {
  std::uint64_t h = 0x243f6a8885a308d3ULL;
  for (std::size_t i = 0; i < d; ++i) h = splitmix64(h ^ static_cast<std::uint64_t>(key[i]));
  return static_cast<std::size_t>(h);
}

inline bool keys_equal(const std::int64_t* a, const std::int64_t* b, std::size_t d) {
  for (std::size_t i = 0; i < d; ++i) {
    if (a[i] != b[i]) return false;
  }
  return true;
}

/// What one (x, a) drew: entry e has the grid key keys[e d, (e + 1) d) and counts[e] of the C
/// draws. On the sample path an entry whose key found its cache slot taken is a single draw
/// marked overflow (its key may repeat another entry's); on the counts path entries may
/// repeat a key (two outcomes with one next state). Linking merges both.
struct GridDraw {
  std::vector<std::int64_t> keys;
  std::vector<std::uint32_t> counts;
  std::vector<std::uint8_t> overflow;
  double reward = 0;  ///< the mean sampled reward (counts: R(x, a))
  std::size_t size() const { return counts.size(); }
};

/// Draws for one model, C and eps; owns its scratch, one per thread.
class GridSampler {
 public:
  GridSampler(const Model& model, std::size_t width, double eps, bool counts);
  /// Fills `out` with the C draws of (from, a) from rng. Throws stablerl::Error when a next
  /// state cannot be snapped or the explicit distribution has no mass.
  void draw(State from, std::size_t a, Rng& rng, GridDraw& out);

 private:
  void draw_samples(State from, std::size_t a, Rng& rng, GridDraw& out);
  void draw_counts(State from, std::size_t a, Rng& rng, GridDraw& out);

  const Model& model_;
  std::size_t dim_, width_;
  double eps_;
  bool counts_, integer_grid_;
  std::vector<double> states_, rewards_;
  std::vector<std::int64_t> keys_;
  Transitions transitions_;
  std::vector<std::uint32_t> hits_;
  std::optional<OutcomeCounts> outcomes_;  // counts
  // Per batch: distinct keys so far, through a small direct-mapped cache (see draw_samples).
  static constexpr std::size_t kCacheSlots = 32;
  struct Slot {
    std::uint64_t batch = 0, fp = 0;
    std::size_t entry = 0;
  };
  Slot cache_[kCacheSlots];
  std::uint64_t batch_ = 0;
};

}  // namespace stablerl::detail
