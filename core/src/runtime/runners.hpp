// The threads of a running pipeline: one NodeRunner per node and one TreeRunner for the
// behaviour tree. Each owns its Ports and a control socket through which the runtime asks
// it to stop; everything else it does on its own thread.
//
// A runner's thread holds the runner itself (shared_from_this), and the runner holds all its
// thread can reach: the node (which keeps its plugin library loaded), the leaf libraries,
// the ZeroMQ context its sockets belong to, the logger and its sink, and the RunnerEvents.
// So a thread abandoned at the stop deadline runs on safely after the Runtime is gone.
#pragma once

#include "runtime/ports.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/core/tree/tree.hpp>
#include <vita/node.hpp>

#include <spdlog/logger.h>

#include <atomic>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

namespace vita::core::rt {

// What runners tell the runtime; called from runner threads.
class RunnerEvents {
 public:
  virtual ~RunnerEvents() = default;
  virtual void node_failed(const std::string& node_id, const std::string& error) = 0;
  virtual void stop_requested(const std::string& by, const std::string& reason) = 0;
  virtual void tree_finished(Status status) = 0;
  virtual bool participant_finished(int index) const = 0;
  // Why the pipeline stops ("stop requested: robot: ..."), empty while it runs.
  virtual std::string stop_reason() const = 0;
  // Requested once the pipeline begins to stop, before any node's stop() (Context::stop_token).
  virtual std::stop_token stop_token() const = 0;
};

// Runner threads still running in this process (any runtime's).
int running_threads();

class Runner : public std::enable_shared_from_this<Runner> {
 public:
  Runner(std::string id, int index, std::shared_ptr<spdlog::logger> log, std::shared_ptr<RunnerEvents> events,
         std::shared_ptr<zmq::context_t> context)
      : context_(std::move(context)),
        id_(std::move(id)),
        index_(index),
        log_(std::move(log)),
        events_(std::move(events)) {}
  virtual ~Runner();

  const std::string& id() const { return id_; }
  int index() const { return index_; }
  Ports& ports() { return ports_; }
  spdlog::logger& logger() { return *log_; }

  // Wires the control pair; call before launch().
  void set_control(zmq::socket_t own_end, zmq::socket_t runtime_end);
  // Starts the thread, which keeps this runner alive until it ends; the future is ready once
  // the participant's start() returned. The runner must be owned by a shared_ptr.
  std::future<void> launch();
  void post_stop();
  // Waits for the thread to end; false if it did not within `timeout` (then give_up is set).
  bool join_within(std::chrono::milliseconds timeout);

  bool finished() const { return finished_.load(); }
  bool failed() const { return failed_.load(); }
  std::string error() const;

 protected:
  virtual void run(std::promise<void>& started) = 0;
  // Empties the control socket (its message only wakes a poll; stop_requested_ says why).
  void drain_control();
  void mark_failed(const std::string& error);
  void finish();

  // First, so that it goes last: every socket below must be closed before the context ends.
  std::shared_ptr<zmq::context_t> context_;
  std::string id_;
  int index_;
  std::shared_ptr<spdlog::logger> log_;
  std::shared_ptr<RunnerEvents> events_;
  Ports ports_;
  zmq::socket_t control_;
  zmq::socket_t control_peer_;
  // Set by the runtime's thread (post_stop), read by the runner's own.
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> give_up_{false};

 private:
  std::thread thread_;
  std::atomic<bool> finished_{false};
  std::atomic<bool> failed_{false};
  mutable std::mutex error_mutex_;
  std::string error_;
  std::promise<void> done_;
  std::future<void> done_future_;
};

struct TimerSlot {
  int id = 0;
  std::chrono::nanoseconds period{};
  Clock::time_point next_due;
  bool active = true;
};

class NodeRunner final : public Runner, public Context {
 public:
  NodeRunner(std::string id, int index, std::shared_ptr<spdlog::logger> log, std::shared_ptr<RunnerEvents> events,
             std::shared_ptr<zmq::context_t> context, std::shared_ptr<Node> node,
             std::shared_ptr<const PluginLibrary> library)
      : Runner(std::move(id), index, std::move(log), std::move(events), std::move(context)),
        library_(std::move(library)),
        node_(std::move(node)) {}

  // Context
  const std::string& node_id() const override { return id_; }
  spdlog::logger& log() override { return *log_; }
  void publish(std::string_view port, Message message) override;
  int add_timer(std::chrono::nanoseconds period) override;
  void cancel_timer(int timer_id) override;
  void call(std::string_view service, Message request, std::chrono::milliseconds deadline,
            ReplyHandler on_reply) override;
  CallResult call_sync(std::string_view service, Message request, std::chrono::milliseconds deadline) override;
  void request_stop(std::string reason) override;
  std::string stop_reason() const override { return events_->stop_reason(); }
  std::stop_token stop_token() const override { return events_->stop_token(); }

 private:
  void run(std::promise<void>& started) override;
  void loop();
  // Hands up to `at_most` queued input messages to the node, inputs in turn.
  void deliver_queued(std::size_t at_most);
  bool inputs_done() const;
  void fire_due_timers(Clock::time_point now);
  std::optional<Clock::time_point> next_wakeup() const;

  const Contract& contract() const { return library_->contract(); }

  std::shared_ptr<const PluginLibrary> library_;  // before node_, which its code destroys
  std::shared_ptr<Node> node_;
  std::vector<TimerSlot> timers_;
  int next_timer_id_ = 1;
  bool stopping_ = false;
};

class TreeRunner final : public Runner, public bt::TreeIO {
 public:
  TreeRunner(int index, std::shared_ptr<spdlog::logger> log, std::shared_ptr<RunnerEvents> events,
             std::shared_ptr<zmq::context_t> context, double tick_hz)
      : Runner("tree", index, std::move(log), std::move(events), std::move(context)), tick_hz_(tick_hz) {}

  // `leaf_libraries` hold the code of the tree's plugin leaves.
  void set_tree(std::unique_ptr<bt::Tree> tree, std::vector<std::shared_ptr<const PluginLibrary>> leaf_libraries);
  std::vector<double> lateness_us() const;
  // Read once the tree's thread has ended.
  nlohmann::json blackboard_values() const { return tree_ ? tree_->blackboard_values() : nlohmann::json::object(); }

  // TreeIO
  void publish(const std::string& topic, Message message) override;
  std::optional<Message> take(const std::string& source) override;
  void discard(const std::string& source) override;
  std::uint64_t call(const std::string& service, Message request, std::chrono::milliseconds deadline) override;
  std::optional<CallResult> reply(std::uint64_t call_id) override;
  void cancel(std::uint64_t call_id) override;

 private:
  void run(std::promise<void>& started) override;
  InputPort* find_input(const std::string& source);
  bool pump(Clock::time_point until, bool wake_on_input);

  std::vector<std::shared_ptr<const PluginLibrary>> leaf_libraries_;  // before tree_, whose leaves they hold
  std::unique_ptr<bt::Tree> tree_;
  double tick_hz_;
  std::map<std::uint64_t, std::shared_ptr<std::optional<CallResult>>> calls_;
  mutable std::mutex lateness_mutex_;
  std::vector<double> lateness_us_;
};

}  // namespace vita::core::rt
