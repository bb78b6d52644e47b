#pragma once
// Tests' own count of the servers an action wastes, written apart from the library's
// wasted_servers so that the tests check it rather than repeat it.

#include "stablerl/models/queueing.hpp"

namespace stablerl::test_support {

/// Servers that idle or serve an empty class while a class they can serve holds jobs.
inline std::size_t wasted_capacity(const QueueingModel& q, State s, std::size_t a) {
  std::size_t n = 0;
  for (std::size_t srv = 0; srv < q.num_servers(); ++srv) {
    const int k = q.served_class(a, srv);
    if (k >= 0 && s[static_cast<std::size_t>(k)] > 0) continue;
    for (std::size_t j = 0; j < q.num_classes(); ++j) {
      if (q.service_rate(srv, j) > 0 && s[j] > 0) {
        ++n;
        break;
      }
    }
  }
  return n;
}

}  // namespace stablerl::test_support
