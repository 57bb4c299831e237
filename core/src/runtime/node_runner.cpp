#include <limits>
#include "runtime/runners.hpp"

#include <algorithm>

namespace vita::core::rt {

namespace {
std::atomic<int> threads_running{0};
}  // namespace

int running_threads() { return threads_running.load(); }

Runner::~Runner() {
  // Joinable only when the last owner is the runner's own thread, ending after an abandoned
  // stop (see Runtime::stop).
  if (thread_.joinable()) thread_.detach();
}

void Runner::set_control(zmq::socket_t own_end, zmq::socket_t runtime_end) {
  control_ = std::move(own_end);
  control_peer_ = std::move(runtime_end);
}

std::future<void> Runner::launch() {
  auto started = std::make_shared<std::promise<void>>();
  auto started_future = started->get_future();
  done_future_ = done_.get_future();
  threads_running.fetch_add(1);
  thread_ = std::thread([self = shared_from_this(), started]() mutable {
    self->run(*started);
    self->finish();
    self.reset();  // the runner and all it holds may go here, on this thread
    threads_running.fetch_sub(1);
  });
  return started_future;
}

void Runner::post_stop() {
  if (stop_requested_.exchange(true)) return;
  control_peer_.send(zmq::buffer(std::string_view("stop")), zmq::send_flags::dontwait);
}

bool Runner::join_within(std::chrono::milliseconds timeout) {
  if (!thread_.joinable()) return true;
  if (done_future_.wait_for(timeout) != std::future_status::ready) {
    give_up_ = true;
    if (done_future_.wait_for(std::chrono::milliseconds(200)) != std::future_status::ready) return false;
  }
  thread_.join();
  return true;
}

std::string Runner::error() const {
  std::lock_guard lock(error_mutex_);
  return error_;
}

void Runner::drain_control() {
  zmq::message_t m;
  while (control_.recv(m, zmq::recv_flags::dontwait)) {
  }
}

void Runner::mark_failed(const std::string& error) {
  {
    std::lock_guard lock(error_mutex_);
    error_ = error;
  }
  failed_ = true;
  log_->error("{}", error);
  events_->node_failed(id_, error);
}

void Runner::finish() {
  // Sockets belong to this thread: close them here, before the runtime ends the context.
  for (auto& o : ports_.outputs) {
    o.pub.close();
    if (o.pub_block) o.pub_block->close();
  }
  ports_.close_inputs();
  for (auto& s : ports_.services) s.router.close();
  for (auto& c : ports_.clients) c.dealer.close();
  control_.close();
  log_->flush();
  finished_ = true;
  done_.set_value();
}

// ---- NodeRunner: Context -------------------------------------------------------------

void NodeRunner::publish(std::string_view port, Message message) {
  OutputPort* out = ports_.find_output(port);
  if (!out) throw std::invalid_argument("node '" + id_ + "' has no output port '" + std::string(port) + "'");
  ports_.publish(*out, std::move(message), give_up_);
}

int NodeRunner::add_timer(std::chrono::nanoseconds period) {
  if (period <= std::chrono::nanoseconds::zero()) throw std::invalid_argument("timer period must be positive");
  TimerSlot slot;
  slot.id = next_timer_id_++;
  slot.period = period;
  slot.next_due = Clock::now() + period;
  timers_.push_back(slot);
  return slot.id;
}

void NodeRunner::cancel_timer(int timer_id) {
  for (auto& t : timers_)
    if (t.id == timer_id) t.active = false;
}

void NodeRunner::call(std::string_view service, Message request, std::chrono::milliseconds deadline,
                      ReplyHandler on_reply) {
  ClientPort* client = ports_.find_client(service);
  if (!client) {
    if (!contract().find_call(service))
      throw std::invalid_argument("node '" + id_ + "' does not declare a call to '" + std::string(service) + "'");
    on_reply({CallResult::Status::not_connected, {}, "service '" + std::string(service) + "' is not wired"});
    return;
  }
  ports_.call(*client, std::move(request), deadline, std::move(on_reply));
}

CallResult NodeRunner::call_sync(std::string_view service, Message request, std::chrono::milliseconds deadline) {
  ClientPort* client = ports_.find_client(service);
  if (!client) {
    if (!contract().find_call(service))
      throw std::invalid_argument("node '" + id_ + "' does not declare a call to '" + std::string(service) + "'");
    return {CallResult::Status::not_connected, {}, "service '" + std::string(service) + "' is not wired"};
  }
  return ports_.call_sync(*client, std::move(request), deadline);
}

void NodeRunner::request_stop(std::string reason) { events_->stop_requested(id_, reason); }

// ---- NodeRunner: the thread ------------------------------------------------------------

void NodeRunner::run(std::promise<void>& started) {
  try {
    node_->start(*this);
  } catch (const std::exception& e) {
    mark_failed("node '" + id_ + "' failed in start(): " + e.what());
    started.set_exception(std::make_exception_ptr(std::runtime_error(error())));
    ports_.publish_end_of_stream(give_up_);
    return;
  }
  started.set_value();
  loop();
}

bool NodeRunner::inputs_done() const {
  for (const auto& in : ports_.inputs) {
    if (!in.open || in.eos) continue;
    // A producer still running (a cycle in the graph) is not waited for.
    if (events_->participant_finished(in.producer)) return false;
  }
  return !ports_.has_queued();
}

std::optional<Clock::time_point> NodeRunner::next_wakeup() const {
  std::optional<Clock::time_point> t = ports_.next_call_deadline();
  if (!stopping_)
    for (const auto& timer : timers_)
      if (timer.active && (!t || timer.next_due < *t)) t = timer.next_due;
  return t;
}

void NodeRunner::fire_due_timers(Clock::time_point now) {
  // Index loop: a callback may add timers.
  for (std::size_t i = 0; i < timers_.size(); ++i) {
    if (!timers_[i].active || timers_[i].next_due > now) continue;
    const int timer_id = timers_[i].id;
    // Stay on the grid start + k*period: a late tick does not push the next ones back, and
    // ticks missed entirely are skipped rather than fired in a burst.
    auto& t = timers_[i];
    t.next_due += t.period;
    if (t.next_due <= now) {
      const auto behind = (now - t.next_due) / t.period + 1;
      t.next_due += behind * t.period;
    }
    node_->on_timer(*this, timer_id);
  }
  // Cancelled timers go, so that a node re-arming a timer on every tick (cancel, then add
  // with the next interval: irregular intervals) does not lengthen the list scanned here.
  std::erase_if(timers_, [](const TimerSlot& t) { return !t.active; });
}

void NodeRunner::deliver_queued(std::size_t at_most) {
  for (std::size_t n = 0; n < at_most; ++n) {
    auto delivery = ports_.next_delivery();
    if (!delivery) break;
    Input input{delivery->input->port, delivery->message, delivery->dropped_before};
    node_->on_message(*this, input);
  }
}

void NodeRunner::loop() {
  bool failed_here = false;
  try {
    // One ppoll over every socket's ZMQ_FD, the control socket's included: sockets known to
    // be empty cost nothing until they signal (see Readiness), and timers wake it to the
    // nanosecond rather than to zmq::poll's millisecond.
    drain_control();
    while (true) {
      std::optional<Clock::duration> timeout;
      if (ports_.has_queued()) timeout = Clock::duration::zero();
      else if (auto wake = next_wakeup()) timeout = *wake - Clock::now();
      if (stopping_ && (!timeout || *timeout > std::chrono::milliseconds(10)))
        timeout = std::chrono::milliseconds(10);  // re-check whether producers finished
      if (ports_.wait(timeout, &control_)) drain_control();

      if (stop_requested_.load()) stopping_ = true;
      if (give_up_) break;
      ports_.drain_inputs();
      // A request is answered after the input messages that arrived before it: a burst of
      // samples and then the call that sums them up (the session's observe) must not race.
      if (ports_.requests_ready()) deliver_queued(std::numeric_limits<std::size_t>::max());
      ports_.serve_requests([this](std::string_view service, const Message& request) {
        return node_->on_request(*this, service, request);
      });
      ports_.handle_replies();
      const auto now = Clock::now();
      ports_.expire_calls(now);
      if (!stopping_) fire_due_timers(now);

      // One message per input per round keeps inputs fair and queues honest: the sockets
      // are drained again before the next round.
      deliver_queued(ports_.inputs.size());
      if (stopping_ && inputs_done()) break;
    }
  } catch (const std::exception& e) {
    failed_here = true;
    mark_failed("node '" + id_ + "' failed: " + e.what());
    // Stop reading, so that producers with a `block` queue to this node are not held up.
    ports_.close_inputs();
  }
  ports_.cancel_all_calls();
  try {
    node_->stop(*this);
  } catch (const std::exception& e) {
    if (!failed_here) mark_failed("node '" + id_ + "' failed in stop(): " + e.what());
  }
  ports_.publish_end_of_stream(give_up_);
}

}  // namespace vita::core::rt
