#include "tree_node.hpp"

#include <spdlog/spdlog.h>

#include <exception>

namespace vita::core::bt {

Status TreeNode::tick() {
  if (completed(status_)) set_status(Status::idle);
  Status s = Status::failure;
  try {
    s = on_tick();
  } catch (const std::exception& e) {
    // One broken node fails its branch instead of taking the whole tree (and runtime) down.
    ctx_.log.error("tree node '{}' ({}) failed: {}", id_, type_, e.what());
    s = Status::failure;
  }
  if (s == Status::idle) {
    ctx_.log.error("tree node '{}' ({}) returned IDLE from a tick; treated as FAILURE", id_, type_);
    s = Status::failure;
  }
  set_status(s);
  if (completed(s)) on_finished();
  return s;
}

void TreeNode::halt() {
  if (status_ == Status::running) {
    try {
      on_halt();
    } catch (const std::exception& e) {
      ctx_.log.error("halting tree node '{}' ({}) failed: {}", id_, type_, e.what());
    }
  }
  set_status(Status::idle);
}

void TreeNode::set_status(Status to) {
  if (to == status_) return;
  const Status from = status_;
  status_ = to;
  if (!ctx_.on_change) return;
  // A failing observer (say, the bus refusing the status event) must not leave the tree
  // half-updated; the status has changed either way.
  try {
    ctx_.on_change(StatusChange{id_, type_, from, to, ctx_.tick});
  } catch (const std::exception& e) {
    ctx_.log.error("status change callback failed for '{}': {}", id_, e.what());
  }
}

std::string_view to_string(Category c) {
  switch (c) {
    case Category::control: return "control";
    case Category::decorator: return "decorator";
    case Category::condition: return "condition";
    case Category::action: return "action";
  }
  return "unknown";
}

namespace {
thread_local ClockFn override_clock;
}

ClockOverride::ClockOverride(ClockFn now) : previous_(std::move(override_clock)) { override_clock = std::move(now); }

ClockOverride::~ClockOverride() { override_clock = std::move(previous_); }

ClockFn clock_for_new_tree() {
  if (override_clock) return override_clock;
  return [] { return std::chrono::steady_clock::now(); };
}

}  // namespace vita::core::bt
