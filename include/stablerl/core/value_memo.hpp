#pragma once
// A small direct-mapped memo of the values of a state's next states, for
// Model::sample_value_sums. The vanilla oracle's last sampled level revisits the same few states
// tens of thousands of times per call (two_queue at (C, H) = (8, 6): 131,072 (node, action)
// pairs over fewer than 100 states), and a model that forms the values of every outcome before
// it draws spends as long on that as on the draws at C = 8. One memo belongs to one caller
// (one thread) and one model.

#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

namespace stablerl {

/// Memo slots keyed by a state of up to kMaxDim coordinates and a tag (the model's choice: the
/// action and the kind of draws); each holds up to kMaxValues values.
class ValueMemo {
 public:
  static constexpr std::size_t kMaxDim = 8, kMaxValues = 64, kSlots = 512;
  /// The memory the slots take once allocated (320 KiB).
  static constexpr std::size_t bytes();

  /// The values stored for (state, tag), or nullptr (always for more than kMaxDim coordinates).
  const double* find(std::span<const double> state, std::uint64_t tag) const {
    if (slots_.empty() || state.size() > kMaxDim) return nullptr;
    const Slot& slot = slots_[index(state, tag)];
    return slot.tag == tag && same(slot, state) ? slot.values.data() : nullptr;
  }
  /// The slot for (state, tag), claimed for it (whatever it held is dropped): the caller writes
  /// the values there before the next find. The first call allocates the slots (bytes()).
  /// Throws std::length_error, changing nothing, for more than kMaxDim coordinates.
  double* claim(std::span<const double> state, std::uint64_t tag) {
    if (state.size() > kMaxDim) throw std::length_error("ValueMemo: more than kMaxDim coordinates");
    if (slots_.empty()) slots_.resize(kSlots);
    Slot& slot = slots_[index(state, tag)];
    slot.tag = tag;
    slot.dim = state.size();
    slot.state = {};
    std::copy(state.begin(), state.end(), slot.state.begin());
    return slot.values.data();
  }

 private:
  // The values first, on a cache line's start: a call reads the first few (1 line for up to 8
  // outcomes), and its key sits on the lines after them.
  struct alignas(64) Slot {
    std::array<double, kMaxValues> values{};
    std::uint64_t tag = ~std::uint64_t{0};  // no model's tag
    std::size_t dim = 0;
    std::array<double, kMaxDim> state{};
  };
  static std::size_t index(std::span<const double> state, std::uint64_t tag) {
    std::uint64_t h = tag * 0x9E3779B97F4A7C15ULL;
    for (double x : state) h = (h ^ std::bit_cast<std::uint64_t>(x)) * 0xBF58476D1CE4E5B9ULL;
    return static_cast<std::size_t>(h >> 55);  // the top 9 bits: kSlots = 512
  }
  static bool same(const Slot& slot, std::span<const double> state) {
    bool eq = slot.dim == state.size();
    // Bit for bit (a -0 is not a 0 here, so a hit is the very state the values were formed at).
    for (std::size_t k = 0; k < state.size(); ++k) {
      eq &= std::bit_cast<std::uint64_t>(slot.state[k]) == std::bit_cast<std::uint64_t>(state[k]);
    }
    return eq;
  }
  std::vector<Slot> slots_;
};

constexpr std::size_t ValueMemo::bytes() {
  return kSlots * sizeof(Slot);
}

}  // namespace stablerl
