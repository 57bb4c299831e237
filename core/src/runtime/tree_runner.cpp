#include "runtime/runners.hpp"

#include <vita/messages.hpp>

#include <algorithm>
#include <cmath>
#include <thread>

namespace vita::core::rt {

namespace {

// The loader keeps tick_hz in [0.1, 10000]; a spec built otherwise still gets a period the
// loop can divide by (above 1e9 Hz it used to round to 0 ns) and add to now without overflow.
Clock::duration tick_period(double hz) {
  using Seconds = std::chrono::duration<double>;
  const double seconds = std::isfinite(hz) && hz > 0 ? 1.0 / hz : 1.0;
  const double bounded = std::clamp(seconds, 1e-6, 3600.0);
  return std::max(std::chrono::duration_cast<Clock::duration>(Seconds(bounded)), Clock::duration(1));
}

}  // namespace

void TreeRunner::set_tree(std::unique_ptr<bt::Tree> tree,
                          std::vector<std::shared_ptr<const PluginLibrary>> leaf_libraries) {
  leaf_libraries_ = std::move(leaf_libraries);
  tree_ = std::move(tree);
  tree_->on_status_change([this](const bt::StatusChange& change) {
    msg::Record record;
    record.fields = {{"node", change.node_id},
                     {"type", change.type},
                     {"from", std::string(to_string(change.from))},
                     {"to", std::string(to_string(change.to))},
                     {"tick", change.tick}};
    log_->debug("{} ({}) {} -> {}", change.node_id, change.type, to_string(change.from), to_string(change.to));
    publish("status", record.to_message());
  });
}

std::vector<double> TreeRunner::lateness_us() const {
  std::lock_guard lock(lateness_mutex_);
  return lateness_us_;
}

void TreeRunner::publish(const std::string& topic, Message message) {
  OutputPort* out = ports_.find_output(topic);
  if (!out) throw std::invalid_argument("the tree has no output topic '" + topic + "'");
  ports_.publish(*out, std::move(message), give_up_);
}

InputPort* TreeRunner::find_input(const std::string& source) {
  for (auto& in : ports_.inputs)
    if (in.from == source) return &in;
  return nullptr;
}

std::optional<Message> TreeRunner::take(const std::string& source) {
  InputPort* in = find_input(source);
  if (!in || in->queue.empty()) return std::nullopt;
  Message m = std::move(in->queue.front());
  in->queue.pop_front();
  return m;
}

void TreeRunner::discard(const std::string& source) {
  if (InputPort* in = find_input(source)) in->queue.clear();
}

std::uint64_t TreeRunner::call(const std::string& service, Message request, std::chrono::milliseconds deadline) {
  ClientPort* client = nullptr;
  for (auto& c : ports_.clients)
    if (c.target == service) client = &c;
  if (!client) throw std::invalid_argument("the tree has no connection to service '" + service + "'");
  // The handler may run inside ports_.call (a refused send), before the id is known here,
  // so it writes into a slot that exists first.
  auto slot = std::make_shared<std::optional<CallResult>>();
  const std::uint64_t id =
      ports_.call(*client, std::move(request), deadline, [slot](CallResult r) { *slot = std::move(r); });
  calls_[id] = std::move(slot);
  return id;
}

std::optional<CallResult> TreeRunner::reply(std::uint64_t call_id) {
  auto it = calls_.find(call_id);
  if (it == calls_.end() || !*it->second) return std::nullopt;
  CallResult r = std::move(**it->second);
  calls_.erase(it);
  return r;
}

void TreeRunner::cancel(std::uint64_t call_id) {
  ports_.cancel(call_id);
  calls_.erase(call_id);
}

bool TreeRunner::pump(Clock::time_point until, bool wake_on_input) {
  // Serves sockets until shortly before `until`, then sleeps the last stretch: the kernel
  // lets a ppoll timeout run late by 0.1 % of its length (100 µs at 10 Hz), a sleep by the
  // 50 µs timer slack only. A message or a reply the tree may be waiting for returns early
  // (true), so a running tree reacts at once instead of at the next periodic tick.
  constexpr auto kSleepMargin = std::chrono::microseconds(1500);
  while (true) {
    const auto now = Clock::now();
    if (now >= until) break;
    const auto left = until - now;
    if (left <= kSleepMargin) {
      std::this_thread::sleep_until(until);
      break;
    }
    if (ports_.wait(left - kSleepMargin, &control_)) drain_control();
    std::size_t news = ports_.drain_inputs();
    news += ports_.handle_replies();
    news += ports_.expire_calls(Clock::now());
    if (stop_requested_ || give_up_) return false;
    if (news > 0 && wake_on_input) return true;
  }
  // The last stretch was slept: look at the sockets once more, without waiting.
  if (ports_.wait(Clock::duration::zero(), &control_)) drain_control();
  ports_.drain_inputs();
  ports_.handle_replies();
  return false;
}

void TreeRunner::run(std::promise<void>& started) {
  started.set_value();
  drain_control();  // Ports::wait watches it from an empty state
  const auto period = tick_period(tick_hz_);
  auto next_tick = Clock::now() + period;
  bool done = false;
  try {
    while (!stop_requested_ && !give_up_) {
      const bool woken = pump(next_tick, !done && tree_->status() == Status::running);
      if (stop_requested_ || give_up_) break;
      if (woken) {
        // An extra tick between periodic ones; the periodic grid stays as it was.
        const Status status = tree_->tick();
        if (status == Status::success || status == Status::failure) {
          done = true;
          events_->tree_finished(status);
        }
        continue;
      }
      const auto now = Clock::now();
      {
        std::lock_guard lock(lateness_mutex_);
        lateness_us_.push_back(std::chrono::duration<double, std::micro>(now - next_tick).count());
      }
      if (!done) {
        const Status status = tree_->tick();
        if (status == Status::success || status == Status::failure) {
          done = true;
          events_->tree_finished(status);
        }
      }
      next_tick += period;
      if (next_tick <= Clock::now()) {  // a tick overran: skip to the grid point ahead
        const auto behind = (Clock::now() - next_tick) / period + 1;
        next_tick += behind * period;
      }
    }
    tree_->halt();
  } catch (const std::exception& e) {
    mark_failed(std::string("behaviour tree failed: ") + e.what());
  }
  ports_.cancel_all_calls();
  ports_.publish_end_of_stream(give_up_);
}

}  // namespace vita::core::rt
