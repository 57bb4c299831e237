// What a plugin implements (Node) and what the host gives it (Context).
//
// The scheduler owns threads and timing: each node runs on a thread of its own and every
// callback below is called on that thread, one at a time, so a node needs no locks for its
// own state. A callback that throws marks the node failed (see the pipeline's on_failure).
#pragma once

#include <vita/contract.hpp>
#include <vita/message.hpp>

#include <chrono>
#include <functional>
#include <memory>
#include <stop_token>
#include <string>
#include <string_view>

namespace spdlog {
class logger;
}

namespace vita {

// The outcome of a service call.
struct CallResult {
  enum class Status { ok, timeout, remote_error, not_connected, cancelled };
  Status status = Status::ok;
  Message reply;
  std::string error;  // empty when ok

  bool ok() const { return status == Status::ok; }
};
std::string_view to_string(CallResult::Status status);

using ReplyHandler = std::function<void(CallResult)>;

class Context {
 public:
  virtual ~Context() = default;

  virtual const std::string& node_id() const = 0;
  // This node's named logger ("node_id"), at the level set in the pipeline file.
  virtual spdlog::logger& log() = 0;

  // Publishes on one of the contract's output ports; the host stamps seq, clocks and source.
  // With a `block` consumer downstream this waits while that consumer's queue is full.
  virtual void publish(std::string_view port, Message message) = 0;

  // A periodic timer, first firing one period after the call; ticks are scheduled on an
  // absolute grid so they do not drift. Returns the id on_timer() receives.
  virtual int add_timer(std::chrono::nanoseconds period) = 0;
  virtual void cancel_timer(int timer_id) = 0;

  // Calls a service named in the contract's `calls`, wired in the pipeline file. The
  // handler runs on this node's thread, exactly once: with the reply, or with a timeout
  // when the deadline passes first (a late reply is then discarded).
  virtual void call(std::string_view service, Message request, std::chrono::milliseconds deadline,
                    ReplyHandler on_reply) = 0;
  // Blocking variant: waits on this node's thread (other callbacks of this node wait too).
  virtual CallResult call_sync(std::string_view service, Message request, std::chrono::milliseconds deadline) = 0;

  // Asks the host to end the whole pipeline (for example at end of input), as a signal would.
  virtual void request_stop(std::string reason) = 0;
  // Why the pipeline is stopping, for a node's stop() to record: "stop requested: <node>:
  // <reason>", "tree failed: ...", "signal: SIGINT", "node failed: ...". Empty while it runs.
  virtual std::string stop_reason() const { return {}; }
  // Set once the pipeline begins to stop, before any node's stop() is called. A node blocked in
  // a call of its own (an HTTP request to a robot, a model load) polls stopping() or hands the
  // token on (a std::stop_callback, libcurl's progress callback) so that the call ends cleanly
  // at Ctrl-C instead of being abandoned at the stop deadline. The default token never stops.
  virtual std::stop_token stop_token() const { return {}; }
  bool stopping() const { return stop_token().stop_requested(); }
};

// One message delivered to an input port.
struct Input {
  std::string_view port;
  const Message& message;
  std::uint64_t dropped_before = 0;  // messages lost on this input since the previous one
};

class Node {
 public:
  virtual ~Node() = default;

  // Receives every declared parameter, already type- and range-checked and defaulted.
  // Throw ConfigError for combinations the contract cannot express.
  virtual void configure(const Params& params) { (void)params; }
  virtual void start(Context& ctx) { (void)ctx; }
  virtual void on_message(Context& ctx, const Input& input) {
    (void)ctx;
    (void)input;
  }
  virtual void on_timer(Context& ctx, int timer_id) {
    (void)ctx;
    (void)timer_id;
  }
  // Answers a service from the contract's `offers`. Throwing sends the caller a remote_error
  // with the exception's message; the node does not fail.
  virtual Message on_request(Context& ctx, std::string_view service, const Message& request);
  // Called after every input already delivered to this node has been handled.
  virtual void stop(Context& ctx) { (void)ctx; }
};

}  // namespace vita
