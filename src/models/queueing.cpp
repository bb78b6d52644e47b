#include "stablerl/models/queueing.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "stablerl/core/error.hpp"

namespace stablerl {

std::unique_ptr<Model> QueueingModel::truncated(std::int64_t) const {
  return nullptr;
}

const QueueingModel& require_queueing(const Model& model, const std::string& who) {
  if (const QueueingModel* q = model.queueing()) return *q;
  throw Error(who, model.name(),
              "a queueing model (two_queue, single_server, workload or a network); this one has "
              "no classes and servers");
}

std::size_t one_server_action(std::span<const int> per_server, std::size_t classes) {
  if (per_server.size() != 1 || per_server[0] >= static_cast<int>(classes)) {
    throw Error("action", fmt::format("{} server choices", per_server.size()),
                fmt::format("one choice, a queue in 1..{} or idle", classes));
  }
  return static_cast<std::size_t>(std::max(per_server[0], 0));
}

std::unique_ptr<Model> truncate(const Model& model, std::int64_t cap) {
  const QueueingModel& q = require_queueing(model, "model");
  auto box = q.truncated(cap);
  if (!box) {
    throw Error("model", model.name(),
                "a model whose state counts jobs (truncation caps every buffer at an integer)");
  }
  return box;
}

}  // namespace stablerl
